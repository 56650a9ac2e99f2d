"""The online camera–IMU calibration recovers a time offset and a mount rotation from a known motion,
holds its prior when the motion excites nothing, and refuses an estimate far outside its prior."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skytwin.vio.calibration import OnlineCalibration, integrate_gyro
from skytwin.vio.options import CalibrationOptions

K = np.array([[610.0, 0.0, 320.0], [0.0, 610.0, 240.0], [0.0, 0.0, 1.0]])
#: optical → body FLU for a forward-looking camera: z_cam = x_body, x_cam = −y_body, y_cam = −z_body
R_PRIOR = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
T_BC = np.array([0.1, 0.0, 0.05])
#: both states estimated (the shipped default leaves them off)
ON = CalibrationOptions(time_offset=True, extrinsic_rotation=True)
T_PRIOR = np.block([[R_PRIOR, T_BC[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]])


def omega(t: float, scale: float) -> np.ndarray:
    return scale * np.array([0.6 * np.sin(1.3 * t), 0.5 * np.cos(0.9 * t), 0.7 * np.sin(0.7 * t + 1.0)])


class Flight:
    """A body whose attitude follows `omega` (integrated finely) and whose position wanders (`scale` 0: it
    neither turns nor moves)."""

    def __init__(self, scale: float, duration: float = 40.0, dt: float = 1e-3) -> None:
        self.scale = scale
        self.times = np.arange(0.0, duration + 1.0, dt)
        steps = Rotation.from_rotvec(np.stack([omega(t + dt / 2, scale) for t in self.times[:-1]]) * dt)
        rots = [Rotation.identity()]
        for s in steps:
            rots.append(rots[-1] * s)
        self.rots = Rotation.concatenate(rots)

    def R_wb(self, t: float) -> Rotation:
        return self.rots[int(round(t / (self.times[1] - self.times[0])))]

    def p_wb(self, t: float) -> np.ndarray:
        return self.scale * np.array([4.0 * np.sin(0.5 * t), 3.0 * np.cos(0.4 * t), 0.3 * np.sin(t)]) + [0, 0, 3.0]

    def v_wb(self, t: float) -> np.ndarray:
        return self.scale * np.array([2.0 * np.cos(0.5 * t), -1.2 * np.sin(0.4 * t), 0.3 * np.cos(t)])


def fly(scale: float, rho_true_deg, delta_true: float, options: CalibrationOptions | None = None, seed: int = 0,
        duration: float = 40.0) -> OnlineCalibration:
    rng = np.random.default_rng(seed)
    flight = Flight(scale, duration)
    R_true = Rotation.from_rotvec(np.radians(rho_true_deg)) * Rotation.from_matrix(R_PRIOR)
    cloud = rng.normal(size=(4000, 3))
    cloud = cloud / np.linalg.norm(cloud, axis=1, keepdims=True) * rng.uniform(4.0, 9.0, (4000, 1))
    cal = OnlineCalibration(options or ON, T_PRIOR)
    cal.K = K
    t_imu = 0.0
    for t_kf in np.arange(0.2, duration, 0.05):
        while t_imu <= t_kf + 0.05:  # 100-Hz gyro with white noise, ahead of the frame
            cal.add_gyro(t_imu, omega(t_imu, scale) + rng.normal(0.0, 2e-3, 3))
            t_imu += 0.01
        t_true = t_kf + delta_true  # the image truly exposed at t + δ
        R_wc = flight.R_wb(t_true) * R_true
        p_wc = flight.p_wb(t_true) + flight.R_wb(t_true).apply(T_BC)
        pts = R_wc.inv().apply(flight.p_wb(0.0) + cloud - p_wc)
        ahead = pts[:, 2] > 0.5
        uv = (K @ (pts[ahead] / pts[ahead, 2:3]).T).T[:, :2] + rng.normal(0.0, 0.3, (ahead.sum(), 2))
        inside = (uv[:, 0] >= 0) & (uv[:, 0] < 640) & (uv[:, 1] >= 0) & (uv[:, 1] < 480)
        ids = np.flatnonzero(ahead)[inside]
        # the VIO's velocity is off by a slowly turning 0.15 m/s: the pair translations must absorb it
        v_error = 0.15 * np.array([np.cos(0.2 * t_kf), np.sin(0.2 * t_kf), 0.0])
        depth = pts[ahead][inside, 2] * (1.0 + rng.normal(0.0, 0.01, inside.sum()))
        cal.add_frame(t_kf, ids, uv[inside], depth, flight.v_wb(t_kf) + v_error, flight.R_wb(t_kf).as_matrix(),
                      np.zeros(3))
    return cal


def test_gyro_integration_matches_the_closed_form_of_a_constant_rate():
    times = np.arange(0.0, 1.0, 0.01)
    rates = np.tile([0.3, -0.2, 0.5], (len(times), 1))
    R = integrate_gyro(times, rates, np.zeros(3), 0.123, 0.789)
    assert np.allclose(R.as_rotvec(), np.array([0.3, -0.2, 0.5]) * (0.789 - 0.123), atol=1e-12)


def test_recovers_the_time_offset_and_the_mount_rotation_from_an_exciting_motion():
    rho_true = np.array([0.4, -0.5, 0.3])
    cal = fly(1.0, rho_true, -0.006)
    assert cal.history, cal.stats
    est = cal.history[-1]
    rho_err = np.degrees(np.linalg.norm(est.rotation_error_rad - np.radians(rho_true)))
    assert abs(est.time_offset_s + 0.006) < 1e-3, (est.time_offset_s, cal.stats)
    assert rho_err < 0.2, (np.degrees(est.rotation_error_rad), cal.stats)  # the targets: 1 ms, 0.2°
    # ≥ 3× closer than the prior (which is off by the whole of ρ and δ), and the σ says it is observed
    assert rho_err < np.linalg.norm(rho_true) / 3 and abs(est.time_offset_s + 0.006) < 0.006 / 3
    assert est.time_offset_sigma_s < 0.1 * cal.options.time_offset_prior_sigma_s
    assert np.degrees(est.rotation_sigma_rad).max() < 0.1 * cal.options.rotation_prior_sigma_deg
    assert cal.applied_rotation() is not None and cal.applied_time_offset() == pytest.approx(est.time_offset_s)


def test_a_motion_that_excites_nothing_leaves_the_prior_and_its_sigma():
    cal = fly(0.0, [0.4, -0.5, 0.3], -0.006)
    assert cal.stats["pairs"] > 0
    assert cal.applied_rotation() is None and cal.applied_time_offset() == 0.0
    o = cal.options
    for est in cal.history:  # solved, but the prior still holds it, and its σ says so
        assert est.time_offset_sigma_s > o.apply_below * o.time_offset_prior_sigma_s
        assert abs(est.time_offset_s) < 1.5 * est.time_offset_sigma_s
        assert np.degrees(est.rotation_sigma_rad).min() > 0.8 * o.rotation_prior_sigma_deg


def test_an_estimate_far_outside_its_prior_is_refused():
    options = ON.model_copy(update={"rotation_prior_sigma_deg": 0.5, "gate_sigmas": 3.0})
    cal = fly(1.0, [6.0, 0.0, 0.0], 0.0, options, duration=12.0)
    assert cal.stats["refused"] > 0
    if cal.history:  # anything accepted sits inside the gate
        assert np.degrees(np.linalg.norm(cal.history[-1].rotation_error_rad)) <= 1.5 + 1e-9


def test_switched_off_it_estimates_nothing():
    cal = fly(1.0, [0.4, -0.5, 0.3], -0.006, CalibrationOptions(time_offset=False, extrinsic_rotation=False),
              duration=6.0)
    assert not cal.history and cal.stats["pairs"] == 0
