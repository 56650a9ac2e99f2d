"""IMU model: specific force and angular rate in body FLU from simulator truth.

    f_true = R_wbᵀ · (a_world − g_world),  g_world = (0, 0, −9.80665) m/s²   (static, level: f = +9.81 up)
    ω_true = angular_velocity_body
    y = sat( (I + diag(s)) · M · x_true + b + n )

with white noise n (discrete σ = N·√rate from the density N), bias b = Gauss–Markov (stationary
σ = 1.0755·B for bias instability B, correlation time τ) + optional pure random walk, scale-factor
errors s and a small misalignment rotation M. The body frame is the IMU frame (T_BS = I).

Random numbers: one Generator for the whole IMU. At construction it draws 6 normals (initial GM
biases, stationary); then each sample draws exactly 18 normals [gyro white, accel white, gyro GM,
accel GM, gyro RW, accel RW] × 3, so a batch of N samples and N single steps give the same values.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from skytwin.core.checks import check_finite
from skytwin.core.errors import SensorError
from skytwin.core.frames import STANDARD_GRAVITY_M_S2
from skytwin.core.measurements import BodyState, ImuSample
from skytwin.core.scenario import ImuConfig
from skytwin.vehicle.sensors.processes import gauss_markov, gm_phi, gm_sigma_for_bias_instability, white_sigma
from skytwin.vehicle.sensors.vibration import RotorVibration

#: Standard gravity [m/s²] (ISO 80000-3 / CGPM 1901).
STANDARD_GRAVITY = STANDARD_GRAVITY_M_S2
GRAVITY_WORLD = np.array([0.0, 0.0, -STANDARD_GRAVITY])  # ENU


@dataclass(frozen=True)
class ImuBatch:
    """N IMU samples as arrays: t [s] (N), gyro [rad/s] and accel [m/s²] (N×3, body FLU), and the true
    biases that were added (N×3 each; evaluation truth for state_groundtruth_estimate0)."""

    t: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    bias_gyro_rad_s: np.ndarray
    bias_accel_m_s2: np.ndarray

    def samples(self) -> list[ImuSample]:
        return [ImuSample(float(t), g, a) for t, g, a in zip(self.t, self.gyro_rad_s, self.accel_m_s2, strict=True)]


def specific_force_body(quat_wxyz: np.ndarray, acceleration_world: np.ndarray) -> np.ndarray:
    """True specific force [m/s²] in body FLU for N attitudes (N×4 wxyz) and accelerations (N×3, ENU)."""
    q = np.atleast_2d(np.asarray(quat_wxyz, dtype=float))
    rotation = Rotation.from_quat(q[:, [1, 2, 3, 0]])
    return rotation.inv().apply(np.atleast_2d(acceleration_world) - GRAVITY_WORLD)


class ImuModel:
    """A seeded IMU. `measure(state)` for streaming, `measure_batch(...)` for arrays.

    Args:
        config: the scenario's `imu` section (continuous-time units).
        rng: this IMU's own Generator (e.g. `scenario.rng("imu0")`).
        noise: False switches every random term off (truth-only output, for signature tests).
    """

    def __init__(self, config: ImuConfig, rng: np.random.Generator, noise: bool = True,
                 vibration: RotorVibration | None = None) -> None:
        self.config = config
        #: rotor vibration added to the truth (before scale and misalignment), from the states' rotor speeds
        self.vibration = vibration
        self.rate_hz = float(config.rate_hz)
        self.dt = 1.0 / self.rate_hz
        self._rng = rng
        self._noise = noise
        c = config
        self._white = np.array([white_sigma(c.gyro_noise_density, self.rate_hz)] * 3
                               + [white_sigma(c.accel_noise_density, self.rate_hz)] * 3)
        self._gm_sigma = (gm_sigma_for_bias_instability(c.gyro_bias_instability),
                          gm_sigma_for_bias_instability(c.accel_bias_instability))
        self._gm_phi = (gm_phi(self.dt, c.gyro_bias_tau_s), gm_phi(self.dt, c.accel_bias_tau_s))
        self._rw_step = np.array([c.gyro_random_walk] * 3 + [c.accel_random_walk] * 3) * np.sqrt(self.dt)
        self._gain_gyro = np.diag(1.0 + np.asarray(c.gyro_scale_factor)) @ Rotation.from_rotvec(
            c.gyro_misalignment_rad).as_matrix()
        self._gain_accel = np.diag(1.0 + np.asarray(c.accel_scale_factor)) @ Rotation.from_rotvec(
            c.accel_misalignment_rad).as_matrix()
        initial = rng.standard_normal(6)
        self._gm_state = np.concatenate([initial[:3] * self._gm_sigma[0], initial[3:] * self._gm_sigma[1]])
        if not noise:
            self._gm_state[:] = 0.0
        self._rw_state = np.zeros(6)

    @property
    def bias(self) -> tuple[np.ndarray, np.ndarray]:
        """Current true (gyro [rad/s], accel [m/s²]) bias in body FLU."""
        total = self._gm_state + self._rw_state
        return total[:3].copy(), total[3:].copy()

    def kalibr_noise(self) -> dict[str, float]:
        """Kalibr-style continuous-time figures for imu0/sensor.yaml.

        `*_random_walk` is the bias driving-noise density: the GM's √(2σ²/τ) combined with any pure
        random walk, which is what a VIO's bias random-walk process noise should be.
        """
        c = self.config
        gyro_rw = float(np.hypot(c.gyro_random_walk, self._gm_sigma[0] * np.sqrt(2.0 / c.gyro_bias_tau_s)))
        accel_rw = float(np.hypot(c.accel_random_walk, self._gm_sigma[1] * np.sqrt(2.0 / c.accel_bias_tau_s)))
        return {
            "gyroscope_noise_density": float(c.gyro_noise_density),
            "gyroscope_random_walk": gyro_rw,
            "accelerometer_noise_density": float(c.accel_noise_density),
            "accelerometer_random_walk": accel_rw,
        }

    def measure(self, state: BodyState) -> ImuSample:
        """One sample from one truth state."""
        rotors = None if state.rotor_speed_rev_s is None else state.rotor_speed_rev_s[None, :]
        batch = self.measure_batch(
            np.array([state.t]), state.acceleration_world[None, :], state.quat_wxyz[None, :],
            state.angular_velocity_body[None, :], rotors,
        )
        return ImuSample(float(state.t), batch.gyro_rad_s[0], batch.accel_m_s2[0])

    def measure_states(self, states: Sequence[BodyState]) -> ImuBatch:
        """A batch from a sequence of truth states."""
        rotors = None
        if self.vibration is not None and all(s.rotor_speed_rev_s is not None for s in states):
            rotors = np.array([s.rotor_speed_rev_s for s in states])
        return self.measure_batch(
            np.array([s.t for s in states]), np.array([s.acceleration_world for s in states]),
            np.array([s.quat_wxyz for s in states]), np.array([s.angular_velocity_body for s in states]), rotors,
        )

    def measure_batch(self, t: np.ndarray, acceleration_world: np.ndarray, quat_wxyz: np.ndarray,
                      angular_velocity_body: np.ndarray, rotor_speed_rev_s: np.ndarray | None = None) -> ImuBatch:
        """N samples from truth arrays: t (N) [s], acceleration (N×3, ENU), attitude (N×4 wxyz, body→world),
        angular velocity (N×3, body FLU), and the rotor speeds (N×4 [rev/s], for the vibration; None: none).
        Samples are assumed evenly spaced at `rate_hz`."""
        t = np.asarray(t, dtype=float)
        n = t.shape[0]
        for name, value in (("acceleration_world", acceleration_world), ("quat_wxyz", quat_wxyz),
                            ("angular_velocity_body", angular_velocity_body)):
            try:
                check_finite(value, f"ImuModel input {name}")
            except ValueError as error:
                raise SensorError(str(error)) from None
        f_true = specific_force_body(quat_wxyz, acceleration_world)
        w_true = np.atleast_2d(np.asarray(angular_velocity_body, dtype=float))
        if self.vibration is not None and rotor_speed_rev_s is not None and self._noise:
            shake = self.vibration.sample(t, rotor_speed_rev_s)
            w_true, f_true = w_true + shake[:, :3], f_true + shake[:, 3:]
        gyro = w_true @ self._gain_gyro.T
        accel = f_true @ self._gain_accel.T
        if self._noise:
            draws = self._rng.standard_normal((n, 18))
            white = draws[:, :6] * self._white
            gm = np.empty((n, 6))
            gm[:, :3] = gauss_markov(self._gm_state[:3], draws[:, 6:9], self._gm_phi[0], self._gm_sigma[0])
            gm[:, 3:] = gauss_markov(self._gm_state[3:], draws[:, 9:12], self._gm_phi[1], self._gm_sigma[1])
            rw = self._rw_state + np.cumsum(draws[:, 12:18] * self._rw_step, axis=0)
            self._gm_state = gm[-1].copy()
            self._rw_state = rw[-1].copy()
            bias = gm + rw
            gyro = gyro + bias[:, :3] + white[:, :3]
            accel = accel + bias[:, 3:] + white[:, 3:]
        else:
            bias = np.zeros((n, 6))
        g_sat, a_sat = self.config.gyro_saturation_rad_s, self.config.accel_saturation_m_s2
        return ImuBatch(t, np.clip(gyro, -g_sat, g_sat), np.clip(accel, -a_sat, a_sat), bias[:, :3], bias[:, 3:])

    def static_batch(self, n: int, t0: float = 0.0, quat_wxyz: np.ndarray = (1.0, 0.0, 0.0, 0.0)) -> ImuBatch:
        """N samples of a motionless IMU at attitude `quat_wxyz` (for characterisation)."""
        t = t0 + np.arange(n) * self.dt
        return self.measure_batch(t, np.zeros((n, 3)), np.tile(np.asarray(quat_wxyz, float), (n, 1)), np.zeros((n, 3)))
