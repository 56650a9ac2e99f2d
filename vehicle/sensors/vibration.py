"""Rotor vibration at the IMU: tones at each rotor's speed and blade-pass frequency, through a mount model.

A quadrotor's IMU sees the rotors: each rotor's imbalance shakes the frame at its rotation rate n_i
(1×) and its blades at the blade-pass rate (2× for two blades). The frame's amplitude grows with n_i²
(centripetal force). Between the frame and the sensor:
- the flight controller's soft mount: a second-order isolator at `mount_hz` with damping ratio `mount_damping`,
  |H| = √((1 + (2ζr)²) / ((1 − r²)² + (2ζr)²)), r = f / f_mount;
- the sensor's digital low-pass (MPU-6000 `DLPF_CFG` 3: about 42 Hz), taken as 2nd-order Butterworth,
  |H| = 1/√(1 + (f/f_c)⁴).

The output is sampled at the IMU rate, so tones above its Nyquist alias, as on a real rig. Phases are
integrated from the rotor speeds at the samples; the per-rotor, per-axis amplitudes (±50 %) and phases are
drawn once per seed (stream "imu0.vibration"), so the IMU's own noise stream is untouched.

Defaults: 3 m/s² (z) and 1.5 m/s² (x, y) of frame vibration per rotor at 80 rev/s, and 0.05 rad/s of gyro, a
moderately balanced 9-inch quad on a gel-mounted controller. ArduPilot's vibration guide calls raw
accelerometer levels under 30 m/s² acceptable and well-mounted frames show a few m/s². In a still-air hover
of the default vehicle this gives an accel-z std of 0.081 m/s² at 100 Hz, against 0.024 m/s² from white noise
alone (20 s, seed 1000).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class VibrationParams:
    """Frame vibration per rotor at `reference_rev_s`, the mount and the sensor's low-pass (see the module)."""

    accel_m_s2: tuple[float, float, float] = (1.5, 1.5, 3.0)  # 1× tone amplitude per body axis, per rotor
    gyro_rad_s: tuple[float, float, float] = (0.05, 0.05, 0.02)
    blade_pass_fraction: float = 0.5  # 2× tone amplitude relative to the 1×
    reference_rev_s: float = 80.0  # rotor speed the amplitudes are given at
    mount_hz: float = 25.0
    mount_damping: float = 0.3
    dlpf_hz: float = 42.0


def mount_gain(f_hz: np.ndarray, p: VibrationParams) -> np.ndarray:
    """Amplitude gain from the frame to the sensor's output at frequency `f_hz` (mount × digital low-pass)."""
    r = np.asarray(f_hz, float) / p.mount_hz
    two_zr = 2.0 * p.mount_damping * r
    mount = np.sqrt((1.0 + two_zr**2) / ((1.0 - r**2) ** 2 + two_zr**2))
    return mount / np.sqrt(1.0 + (np.asarray(f_hz, float) / p.dlpf_hz) ** 4)


class RotorVibration:
    """Vibration added to the IMU's gyro [rad/s] and accel [m/s²], body FLU, from the rotor speeds."""

    HARMONICS = (1, 2)

    def __init__(self, rng: np.random.Generator, params: VibrationParams | None = None) -> None:
        self.params = params or VibrationParams()
        shape = (len(self.HARMONICS), 4, 6)  # harmonic × rotor × (gyro xyz, accel xyz)
        self._spread = rng.uniform(0.5, 1.5, shape)
        self._phase0 = rng.uniform(0.0, 2.0 * np.pi, shape)
        self._rotor_phase = rng.uniform(0.0, 2.0 * np.pi, 4)  # rev·2π of each rotor, integrated over time
        p = self.params
        self._axis = np.array([*p.gyro_rad_s, *p.accel_m_s2])
        self._last_t: float | None = None

    def sample(self, t: np.ndarray, rotor_rev_s: np.ndarray) -> np.ndarray:
        """N×6 vibration (gyro, accel) at times `t` (N) with rotor speeds `rotor_rev_s` (N×4) [rev/s]."""
        t = np.asarray(t, float)
        n = np.asarray(rotor_rev_s, float).reshape(-1, 4)
        dt = np.diff(t, prepend=t[0] if self._last_t is None else self._last_t)
        self._last_t = float(t[-1])
        phase = np.empty_like(n)  # one sample at a time: a batch and single calls give the same numbers
        current = self._rotor_phase
        for k in range(len(t)):
            current = (current + 2.0 * np.pi * n[k] * dt[k]) % (2.0 * np.pi)
            phase[k] = current
        self._rotor_phase = current
        p = self.params
        out = np.zeros((len(t), 6))
        scale = (n / p.reference_rev_s) ** 2  # N×4
        for h_index, h in enumerate(self.HARMONICS):
            weight = 1.0 if h == 1 else p.blade_pass_fraction
            gain = mount_gain(h * n, p) * scale * weight  # N×4
            angle = h * phase[:, :, None] + self._phase0[h_index][None]  # N×4×6
            out += np.einsum("nr,rk,nrk->nk", gain, self._spread[h_index] * self._axis, np.sin(angle))
        return out
