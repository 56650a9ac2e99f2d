"""Frame helpers built on scipy's Rotation: world ENU, body FLU, camera optical.

Quaternions in skytwin are w-first (`quat_wxyz`); scipy is x-first, so convert here only.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

#: standard gravity [m/s²] (CGPM 1901); in world ENU gravity is (0, 0, −g)
STANDARD_GRAVITY_M_S2 = 9.80665

#: Rotation taking optical-frame vectors (x right, y down, z forward) into a FLU-like camera body
#: frame (x forward, y left, z up): columns are the optical axes expressed in FLU.
R_FLU_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def quat_wxyz_to_rotation(quat_wxyz: np.ndarray) -> Rotation:
    w, x, y, z = np.asarray(quat_wxyz, dtype=float)
    return Rotation.from_quat([x, y, z, w])


def rotation_to_quat_wxyz(rotation: Rotation) -> np.ndarray:
    x, y, z, w = rotation.as_quat()
    return np.array([w, x, y, z])


def make_transform(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """4×4 homogeneous transform from a 3×3 rotation and a translation."""
    T = np.eye(4)
    T[:3, :3] = rotation
    T[:3, 3] = translation
    return T


def invert_transform(T: np.ndarray) -> np.ndarray:
    R, p = T[:3, :3], T[:3, 3]
    return make_transform(R.T, -R.T @ p)


def camera_mount_T_body_camera(pitch_down_deg: float, translation_body: np.ndarray | None = None) -> np.ndarray:
    """T_BS of a forward camera pitched down by `pitch_down_deg`: p_body = T_BS · p_optical."""
    pitch = Rotation.from_euler("y", pitch_down_deg, degrees=True).as_matrix()  # +y pitch tips FLU x down
    t = np.zeros(3) if translation_body is None else np.asarray(translation_body, dtype=float)
    return make_transform(pitch @ R_FLU_OPTICAL, t)


def look_at_T_world_camera(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, 0.0, 1.0)) -> np.ndarray:
    """Optical camera at `eye` looking at `target` in world ENU (image-down roughly along −up)."""
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_transform(np.column_stack([x, y, z]), eye)
