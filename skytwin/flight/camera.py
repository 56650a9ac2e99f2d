"""The rig's camera geometry: intrinsics from the scenario, the mount, the camera pose and its motion.

Frames: world ENU, body FLU, camera optical (x right, y down, z forward); `T_body_camera` maps optical
points into the body (p_body = T_body_camera · p_camera).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from skytwin.core.frames import camera_mount_T_body_camera
from skytwin.core.measurements import BodyState, D435_COLOR_640x480, Intrinsics
from skytwin.core.scenario import Scenario


def camera_intrinsics(scenario: Scenario) -> Intrinsics:
    """The scenario's colour intrinsics: explicit, or the D435's scaled to the resolution."""
    w, h = scenario.camera.resolution
    if scenario.camera.intrinsics is not None:
        fx, fy, cx, cy = scenario.camera.intrinsics
        return Intrinsics(fx, fy, cx, cy, w, h)
    base = D435_COLOR_640x480
    sx, sy = w / base.width, h / base.height
    return Intrinsics(base.fx * sx, base.fy * sy, base.cx * sx, base.cy * sy, w, h)


def camera_mount(scenario: Scenario) -> np.ndarray:
    """T_body_camera (4×4) of the scenario's mount: pitched down `camera.pitch_down_deg`, at the lever arm."""
    return camera_mount_T_body_camera(scenario.camera.pitch_down_deg, scenario.camera.translation_body_m)


def _R_world_body(state: BodyState) -> np.ndarray:
    w, x, y, z = state.quat_wxyz
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def camera_pose(state: BodyState, T_body_camera: np.ndarray) -> np.ndarray:
    """T_world_camera (optical) of the camera mounted at `T_body_camera` on the body in `state`."""
    T_wb = np.eye(4)
    T_wb[:3, :3] = _R_world_body(state)
    T_wb[:3, 3] = state.position_world
    return T_wb @ T_body_camera


def camera_motion(state: BodyState, T_body_camera: np.ndarray):
    """Camera velocity during the exposure in its optical frame: linear (incl. lever arm) [m/s] and angular
    [rad/s], for the motion-blur and rolling-shutter effects."""
    from skytwin.render.camera import CameraMotion

    R_wb = _R_world_body(state)
    R_bc, t_bc = T_body_camera[:3, :3], T_body_camera[:3, 3]
    omega_b = np.asarray(state.angular_velocity_body)
    v_cam_world = np.asarray(state.velocity_world) + R_wb @ np.cross(omega_b, t_bc)
    R_wc = R_wb @ R_bc
    return CameraMotion(linear_velocity=R_wc.T @ v_cam_world, angular_velocity=R_bc.T @ omega_b)
