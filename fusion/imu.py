"""IMU helpers shared by the fusers: arrays from samples, noise from Kalibr sensor.yaml, preintegration.

Frames: body = IMU = FLU; world ENU with gravity (0, 0, −g). Noise figures are Kalibr continuous-time
densities (gyro rad/s/√Hz, accel m/s²/√Hz, random walks per √s), which is what gtsam expects squared.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import gtsam
import numpy as np

from skytwin.core.errors import FusionError
from skytwin.core.frames import STANDARD_GRAVITY_M_S2
from skytwin.core.measurements import ImuSample

GRAVITY_M_S2 = STANDARD_GRAVITY_M_S2  # ENU gravity vector is (0, 0, −g)


@dataclass(frozen=True)
class ImuArrays:
    """N samples: t [s], gyro (N×3) [rad/s], accel (N×3) [m/s²], body FLU."""

    t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray

    @classmethod
    def from_samples(cls, samples: list[ImuSample]) -> ImuArrays:
        if len(samples) < 2:
            raise FusionError(f"imu0: need at least 2 samples, got {len(samples)}")
        t = np.array([s.t for s in samples])
        if not (np.diff(t) > 0).all():
            keep = np.concatenate([[True], np.diff(t) > 0])
            samples = [s for s, k in zip(samples, keep, strict=True) if k]
            t = t[keep]
        return cls(t, np.array([s.gyro_rad_s for s in samples]), np.array([s.accel_m_s2 for s in samples]))

    @cached_property
    def rows(self) -> tuple[list[float], list[np.ndarray], list[np.ndarray]]:
        """(t [s], gyro rows, accel rows) as Python lists, for `integrate`'s sample-by-sample walk, where
        indexing the numpy arrays costs more than gtsam's integration step. Built once per segment."""
        return self.t.tolist(), list(self.gyro), list(self.accel)


@dataclass(frozen=True)
class ImuNoise:
    """Continuous-time IMU noise (Kalibr names), from `imu0/sensor.yaml` key by key.

    A key the file lacks gets a conservative default: the worse end of consumer MEMS IMUs as mounted
    on a vehicle (vibration included), so a log without calibration is not trusted more than it
    deserves; a good IMU is then under-used, never over-trusted.
    """

    gyroscope_noise_density: float = 3e-4  # rad/s/√Hz (≈ 0.017 °/s/√Hz)
    gyroscope_random_walk: float = 3e-5  # rad/s²/√Hz
    accelerometer_noise_density: float = 5e-3  # m/s²/√Hz (≈ 500 µg/√Hz)
    accelerometer_random_walk: float = 3e-4  # m/s³/√Hz

    @classmethod
    def from_yaml(cls, data: dict, source: str = "imu0/sensor.yaml") -> ImuNoise:
        fields = {}
        for name in ("gyroscope_noise_density", "gyroscope_random_walk", "accelerometer_noise_density",
                     "accelerometer_random_walk"):
            if name in data:
                try:
                    value = float(data[name])
                except (TypeError, ValueError):
                    raise FusionError(f"{source}: {name} is not a number ({data[name]!r})") from None
                if not np.isfinite(value):
                    raise FusionError(f"{source}: {name} is not finite ({data[name]!r})")
                fields[name] = max(value, 1e-9)
        return cls(**fields)


def preintegration_params(noise: ImuNoise, noise_scale: float = 1.0,
                          walk_scale: float = 1.0) -> gtsam.PreintegrationCombinedParams:
    """gtsam params for ENU (gravity along −z), every covariance set (gtsam defaults them all to I₃)."""
    params = gtsam.PreintegrationCombinedParams.MakeSharedU(GRAVITY_M_S2)
    params.setGyroscopeCovariance(np.eye(3) * (noise.gyroscope_noise_density * noise_scale) ** 2)
    params.setAccelerometerCovariance(np.eye(3) * (noise.accelerometer_noise_density * noise_scale) ** 2)
    params.setBiasOmegaCovariance(np.eye(3) * (noise.gyroscope_random_walk * walk_scale) ** 2)
    params.setBiasAccCovariance(np.eye(3) * (noise.accelerometer_random_walk * walk_scale) ** 2)
    params.setIntegrationCovariance(np.eye(3) * 1e-8)
    return params


def integrate(pim, imu: ImuArrays, t_a: float, t_b: float) -> None:
    """Integrate imu over [t_a, t_b] into `pim` (zero-order hold: sample i holds until sample i+1)."""
    if t_b <= t_a:
        return
    i = max(int(np.searchsorted(imu.t, t_a, side="right")) - 1, 0)
    times, gyro, accel = imu.rows
    n = len(times)
    t = t_a
    while t < t_b - 1e-12:
        t_next = times[i + 1] if i + 1 < n else np.inf
        end = min(t_next, t_b)
        dt = end - t
        if dt > 1e-12:
            pim.integrateMeasurement(accel[i], gyro[i], dt)
        t = end
        if end >= t_next:
            i += 1


def tilt_from_accel(accel_body: np.ndarray) -> gtsam.Rot3:
    """World-from-body rotation with zero yaw whose up axis matches a mean specific force (at rest)."""
    f = np.asarray(accel_body, dtype=float)
    f = f / np.linalg.norm(f)
    roll = np.arctan2(f[1], f[2])
    pitch = np.arctan2(-f[0], np.hypot(f[1], f[2]))
    return gtsam.Rot3.Ypr(0.0, pitch, roll)


def is_at_rest(gyro: np.ndarray, accel: np.ndarray) -> bool:
    """Whether IMU samples (N×3 each, body) look like a vehicle standing still: little rotation, a
    steady specific force of about g. Fewer than 5 samples cannot tell, and count as moving."""
    if len(gyro) < 5:
        return False
    norm = np.linalg.norm(accel, axis=1)
    return bool(np.linalg.norm(gyro, axis=1).max() < REST_GYRO_RAD_S and norm.std() < REST_ACCEL_STD_M_S2
                and abs(norm.mean() - GRAVITY_M_S2) < REST_ACCEL_BIAS_M_S2)


#: rest detection thresholds: peak rate [rad/s], spread and offset of ‖f‖ from g [m/s²]
REST_GYRO_RAD_S = 0.05
REST_ACCEL_STD_M_S2 = 0.3
REST_ACCEL_BIAS_M_S2 = 0.5


def split_at_gaps(imu: ImuArrays, max_gap_s: float) -> tuple[list[ImuArrays], list[tuple[float, float]]]:
    """The IMU cut wherever two samples are more than `max_gap_s` apart: the segments with ≥ 2 samples,
    and every gap as (t_before, t_after) [s]. Integrating across a gap would hold one sample for its
    whole length, a guess no noise model covers."""
    cuts = np.flatnonzero(np.diff(imu.t) > max_gap_s) + 1
    bounds = np.concatenate([[0], cuts, [len(imu.t)]])
    segments = [ImuArrays(imu.t[a:b], imu.gyro[a:b], imu.accel[a:b])
                for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b - a >= 2]
    gaps = [(float(imu.t[c - 1]), float(imu.t[c])) for c in cuts]
    return segments, gaps
