"""The twin's re-sync trims its controller to the estimate's tilt, so it does not turn away from it within a step;
on the ground nothing is trimmed."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from skytwin.core.measurements import PoseEstimate, Setpoint
from skytwin.twin.predictor import MujocoTwinPredictor, TwinPredictorOptions


def _estimate(t: float, roll_deg: float, z: float = 3.0) -> PoseEstimate:
    q = Rotation.from_euler("x", roll_deg, degrees=True).as_quat()  # xyzw
    return PoseEstimate(t, np.array([0.0, 0.0, z]), np.array([q[3], q[0], q[1], q[2]]),
                        np.diag([0.01] * 3 + [1e-4] * 3), np.zeros(3), status="ok")


def _turn_over_a_step_deg(trim: bool, z: float = 3.0) -> tuple[float, tuple]:
    """Hover for 2 s, then a hard re-sync to a hover tilted by 5° (what a vehicle holding against a wind shows),
    and the twin's rotation over the next 0.1 s."""
    twin = MujocoTwinPredictor(TwinPredictorOptions(resync_mode="hard", use_imu_rate=False, trim_to_attitude=trim))
    for k in range(0, 151):
        twin.update_setpoint(Setpoint(k * 0.02, np.array([0.0, 0.0, z]), np.zeros(3), 0.0))
    twin.update_estimate(_estimate(0.0, 0.0, z))
    twin.predict(2.0)
    twin.update_estimate(_estimate(2.0, 5.0, z))
    q0 = twin.sim.data.qpos[3:7].copy()
    integrator = twin.controller._vel_int
    q1 = twin.predict(2.1).quat_wxyz

    def rotation(q):
        return Rotation.from_quat([q[1], q[2], q[3], q[0]])

    return float(np.degrees((rotation(q0).inv() * rotation(q1)).magnitude())), integrator


def test_a_trimmed_twin_keeps_the_tilt_it_was_resynchronised_to():
    trimmed, integrator = _turn_over_a_step_deg(trim=True)
    untrimmed, _ = _turn_over_a_step_deg(trim=False)
    assert untrimmed > 1.5  # its own still-air cascade levels it within the step
    assert trimmed < 0.5 * untrimmed and trimmed < 1.0
    assert abs(integrator[1]) > 0.5  # the tilt is now held by the integrator (roll about x: a y force)


def test_on_the_ground_the_controller_is_not_trimmed():
    twin = MujocoTwinPredictor(TwinPredictorOptions(resync_mode="hard", trim_to_attitude=True))
    twin.update_setpoint(Setpoint(0.0, np.array([0.0, 0.0, 0.0]), np.zeros(3), 0.0))
    twin.update_estimate(_estimate(0.0, 3.0, z=0.1))
    assert twin.controller._vel_int == (0.0, 0.0, 0.0)


def test_with_fly_in_wind_the_twin_flies_in_the_wind_estimate_it_is_sent():
    from skytwin.core.measurements import WindEstimate

    def drift(fly_in_wind: bool) -> float:
        twin = MujocoTwinPredictor(TwinPredictorOptions(resync_mode="hard", fly_in_wind=fly_in_wind))
        for k in range(0, 101):
            twin.update_setpoint(Setpoint(k * 0.02, np.array([0.0, 0.0, 3.0]), np.zeros(3), 0.0))
        twin.update_estimate(_estimate(0.0, 0.0))
        twin.update_wind(WindEstimate(0.0, np.array([4.0, 0.0, 1.0]), np.eye(3)))
        return float(twin.predict(1.0).position_world[0])

    assert abs(drift(False)) < 0.01  # still air: the hover holds
    assert drift(True) > 0.02  # blown downwind (+x) before its integrator catches up
