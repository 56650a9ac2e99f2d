"""Preintegration against MuJoCo truth: a noise-free, bias-free IMU from the real generator (no camera)."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from skytwin.core.measurements import ImuSample
from skytwin.io.euroc import EurocReader
from skytwin.io.truth import TruthReader
from skytwin.vio.options import ImuNoiseOptions
from skytwin.vio.propagation import Propagator, preintegration_params


@pytest.fixture(scope="module")
def clean_imu_flight(tmp_path_factory):
    """The `aggressive` flight (large rates), 400 Hz IMU with every error term off, no camera, 20 s."""
    from skytwin.core.scenario import CalibrationConfig, load_scenario
    from skytwin.flight.generate import generate

    scenario = load_scenario("aggressive")
    imu = scenario.imu.model_copy(update=dict(rate_hz=400, gyro_noise_density=0.0, gyro_bias_instability=0.0,
                                              accel_noise_density=0.0, accel_bias_instability=0.0))
    # a clean IMU: no calibration error, no vibration or rate random walk either
    scenario = scenario.model_copy(update={"imu": imu, "calibration": CalibrationConfig(perfect=True),
                                           "sensor_realism": "off"})
    out = tmp_path_factory.mktemp("imu") / "clean"
    generate(scenario, out, duration_s=20.0, seed=11, progress=False, camera=False)
    return out


def _pose(p, q_wxyz):
    w, x, y, z = q_wxyz
    return gtsam.Pose3(gtsam.Rot3.Quaternion(w, x, y, z), np.asarray(p, float))


@pytest.mark.parametrize("t0", [6.0, 10.0, 14.0])
def test_one_second_matches_truth(clean_imu_flight, t0):
    samples = EurocReader(clean_imu_flight).imu()
    gt = TruthReader(clean_imu_flight).groundtruth()
    assert np.abs(gt.bias_gyro).max() == 0.0 and np.abs(gt.bias_accel).max() == 0.0
    i0 = int(np.argmin(np.abs(gt.t - t0)))
    i1 = int(np.argmin(np.abs(gt.t - (t0 + 1.0))))
    start = gtsam.NavState(_pose(gt.position_world[i0], gt.quat_wxyz[i0]), gt.velocity_world[i0])
    prop = Propagator(preintegration_params(ImuNoiseOptions(), 9.80665))
    by_t = {round(s.t, 6): s for s in samples}
    prop.reset(gt.t[i0], start, gtsam.imuBias.ConstantBias(), by_t[round(gt.t[i0], 6)])
    for s in samples:
        if gt.t[i0] < s.t <= gt.t[i1]:
            prop.add(ImuSample(s.t, s.gyro_rad_s, s.accel_m_s2))
    nav = prop.predict(gt.t[i1])
    truth = _pose(gt.position_world[i1], gt.quat_wxyz[i1])
    dp = np.linalg.norm(np.asarray(nav.pose().translation()) - np.asarray(truth.translation()))
    dr = np.degrees(np.linalg.norm(gtsam.Rot3.Logmap(nav.pose().rotation().between(truth.rotation()))))
    moved = np.linalg.norm(gt.position_world[i1] - gt.position_world[i0])
    assert moved > 3.0  # a real manoeuvre, not a hover
    print(f"t0={t0}: {dp * 100:.3f} cm, {dr:.4f} deg over {moved:.1f} m")
    assert dp < 0.01, f"position error {dp * 100:.2f} cm over 1 s"
    assert dr < 0.05, f"attitude error {dr:.3f} deg over 1 s"
