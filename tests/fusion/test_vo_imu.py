"""`vo_imu`'s covariance: the VIO's marginals plus the drift its calibration error allows (unit tests)."""

from __future__ import annotations

import numpy as np

from skytwin.core.measurements import PoseEstimate
from skytwin.fusion.options import PoseGraphOptions
from skytwin.fusion.run import calibration_drift_variance, vo_imu_in_enu, without_calibration_drift
from skytwin.fusion.vio_track import VioTrack
from skytwin.io.writer import IMU_HEADER

TILT = np.radians(1.0)  # the VIO's calibration prior: a 1° mount error tilts its travel by 1°
RAW_VAR = 1e-4  # the marginals' position variance [m²]: 1 cm, as a smoother says of itself


def tilted_vio(duration_s: float = 20.0, speed_m_s: float = 5.0) -> VioTrack:
    """A VIO flying east at 5 m/s, level, whose camera tilt makes it climb tan(1°) per metre flown."""
    t = np.arange(0.0, duration_s + 1e-9, 0.2)
    x = speed_m_s * t
    positions = np.column_stack([x, 0.0 * x, 2.0 + np.tan(TILT) * x])
    cov = np.diag([RAW_VAR] * 3 + [1e-6] * 3)
    return VioTrack.from_estimates([PoseEstimate(ti, p, [1.0, 0.0, 0.0, 0.0], cov) for ti, p in
                                    zip(t, positions, strict=True)])


def imu_only_dataset(root):
    """A dataset folder with an IMU and no GPS: `vo_imu` then stays in the VIO's frame."""
    imu = root / "mav0" / "imu0"
    imu.mkdir(parents=True)
    (imu / "data.csv").write_text(f"{IMU_HEADER}\n0,0,0,0,0,0,9.81\n")
    return root


def test_the_drift_grows_from_zero_with_the_path_the_vio_reports():
    vio = tilted_vio()
    path = 100.0 / np.cos(TILT)  # the climb is part of the path; the horizontal path is 100 m
    o = PoseGraphOptions()
    var = calibration_drift_variance(vio, o)
    np.testing.assert_allclose(var[0], 0.0)
    np.testing.assert_allclose(var[-1], [(o.vo_imu_horizontal_drift_per_m * path) ** 2] * 2
                               + [(np.radians(1.0) * 100.0) ** 2], rtol=1e-2)  # the prior's 1°: 1.75 cm/m
    assert np.all(np.diff(var, axis=0) >= 0.0)


def test_vo_imu_describes_its_climb_and_the_graph_input_is_untouched(tmp_path):
    vio = tilted_vio()
    before = vio.cov.copy()
    result = vo_imu_in_enu(imu_only_dataset(tmp_path / "data"), vio)
    assert result.report["frame"] == "vio"
    last = result.causal[-1]
    climb = float(last.position_world[2] - 2.0)  # the whole of it is error: the truth flies level
    nees_z = climb ** 2 / last.covariance[2, 2]
    assert 0.5 < nees_z < 1.5, nees_z  # a drift of the prior's size is a 1-σ event
    assert climb ** 2 / RAW_VAR > 100.0  # the marginals alone call it impossible
    np.testing.assert_allclose(result.causal[0].covariance[:3, :3], np.eye(3) * RAW_VAR, atol=1e-12)
    np.testing.assert_array_equal(vio.cov, before)  # the pose graphs read the VIO's own marginals
    off = vo_imu_in_enu(tmp_path / "data", vio, PoseGraphOptions(vo_imu_climb_per_m=0.0,
                                                                   vo_imu_horizontal_drift_per_m=0.0))
    np.testing.assert_allclose(off.causal[-1].covariance[:3, :3], np.eye(3) * RAW_VAR, atol=1e-12)


def test_a_written_vo_imu_track_goes_back_to_the_marginals_the_graphs_read(tmp_path):
    vio = tilted_vio()
    written = VioTrack.from_estimates(vo_imu_in_enu(imu_only_dataset(tmp_path / "data"), vio).causal)
    assert written.cov[-1, 2, 2] > 100.0 * vio.cov[-1, 2, 2]
    np.testing.assert_allclose(without_calibration_drift(written).cov, vio.cov, atol=1e-12)
