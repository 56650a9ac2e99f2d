"""Gravity-aligned initial state from the first IMU samples.

At rest the accelerometer reads the specific force f = R_wbᵀ·(0, 0, +g): its direction fixes roll and
pitch (yaw is unobservable and set to 0, so the world frame is "gravity-aligned, yaw of the start").
If the samples look static (small accel spread and rotation rate), the mean gyro is the initial gyro
bias and the velocity is zero; otherwise the bias starts at zero (and the velocity too, with a wide
prior). Rotations through gtsam.Rot3.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import gtsam
import numpy as np

from skytwin.core.errors import VioError
from skytwin.core.measurements import ImuSample
from skytwin.vio.options import InitOptions


@dataclass(frozen=True)
class InitialState:
    """R_world_body (gtsam.Rot3), gyro bias [rad/s] (body), whether the start was judged static."""

    t: float
    rotation: gtsam.Rot3
    gyro_bias: np.ndarray
    static: bool


def gravity_aligned_rotation(mean_accel_body: np.ndarray) -> gtsam.Rot3:
    """R_world_body with zero yaw whose body→world image of `mean_accel_body` is +z (world up)."""
    f = np.asarray(mean_accel_body, dtype=float)
    norm = np.linalg.norm(f)
    if not np.isfinite(norm) or norm < 1.0:
        raise VioError(f"initialisation: mean specific force {f.tolist()} m/s² is not gravity-like")
    f = f / norm
    roll = np.arctan2(f[1], f[2])
    pitch = np.arctan2(-f[0], np.hypot(f[1], f[2]))
    return gtsam.Rot3.Ypr(0.0, pitch, roll)


def is_static(samples: Sequence[ImuSample], options: InitOptions) -> bool:
    """At rest: the specific force's magnitude steady (std < `static_accel_std_m_s2`) and no rotation
    (every |ω| < `static_gyro_max_rad_s`) over `samples` (at least two)."""
    if len(samples) < 2:
        return False
    accel = np.array([s.accel_m_s2 for s in samples])
    gyro = np.array([s.gyro_rad_s for s in samples])
    return (float(np.linalg.norm(accel, axis=1).std()) < options.static_accel_std_m_s2
            and float(np.linalg.norm(gyro, axis=1).max()) < options.static_gyro_max_rad_s)


def initial_state(samples: Sequence[ImuSample], options: InitOptions) -> InitialState:
    """The initial attitude and gyro bias from the samples in the last `options.window_s` seconds."""
    if len(samples) < options.min_imu_samples:
        raise VioError(f"initialisation: needs {options.min_imu_samples} IMU samples, got {len(samples)}")
    t_end = samples[-1].t
    window = [s for s in samples if s.t >= t_end - options.window_s]
    if len(window) < 2:
        window = list(samples[-2:])
    accel = np.array([s.accel_m_s2 for s in window])
    gyro = np.array([s.gyro_rad_s for s in window])
    static = is_static(window, options)
    rotation = gravity_aligned_rotation(accel.mean(axis=0))
    bias = gyro.mean(axis=0) if static else np.zeros(3)
    return InitialState(t_end, rotation, bias, static)
