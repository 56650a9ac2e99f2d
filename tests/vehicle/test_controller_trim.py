"""`CascadeController.trim_to_attitude`: after it, the cascade commands the tilt it was handed."""

import numpy as np
from scipy.spatial.transform import Rotation

from skytwin.vehicle.controller import CascadeController
from skytwin.vehicle.params import load_nominal_params
from skytwin.vehicle.state import ControlState

ZERO = [0.0, 0.0, 0.0]


def _state(roll_deg: float, pitch_deg: float, position=(0.0, 0.0, 5.0), velocity=(0.0, 0.0, 0.0)) -> ControlState:
    R = Rotation.from_euler("xyz", [roll_deg, pitch_deg, 0.0], degrees=True).as_matrix()
    return ControlState(1.0, np.array(position, float), np.array(velocity, float), R, np.zeros(3))


def _commanded_tilt_error_deg(controller: CascadeController, state: ControlState, p_ref) -> float:
    controller.update_raw(state, p_ref, ZERO, ZERO, 0.0)
    b3 = controller.attitude_setpoint[:, 2]
    return float(np.degrees(np.arccos(np.clip(b3 @ state.R_world_body[:, 2], -1.0, 1.0))))


def test_a_trimmed_cascade_commands_the_tilt_it_was_handed():
    controller = CascadeController(load_nominal_params())
    state = _state(6.0, -4.0, velocity=(0.5, -0.2, 0.0))
    p_ref = [1.0, 0.5, 5.0]  # a position error too: the trim holds the whole command, not just the wind's share
    assert _commanded_tilt_error_deg(controller, state, p_ref) > 3.0  # untrimmed: it turns towards its own tilt
    controller.reset()
    controller.trim_to_attitude(state, p_ref, ZERO, ZERO)
    assert _commanded_tilt_error_deg(controller, state, p_ref) < 0.05
    assert controller._vel_int[2] == 0.0  # the vertical integrator is left alone


def test_the_trim_is_clamped_to_the_integrator_limit():
    controller = CascadeController(load_nominal_params())
    controller.trim_to_attitude(_state(35.0, 0.0), [0.0, 0.0, 5.0], ZERO, ZERO)
    limit = controller.options.velocity_integral_limit_m_s2
    assert abs(controller._vel_int[1]) == limit and abs(controller._vel_int[0]) < 1e-9
