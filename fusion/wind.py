"""The wind [m/s, world ENU] from the twin's nominal drag model, the accelerometer and the twin EKF's motion.

Model: the twin's body drag, the form the vehicle model uses (F = −k·|v_a|·v_a, k = ½·ρ·C_d·A, v_a = v − w
the velocity relative to the air). The rotors push along body z, so the accelerometer's body x and y axes
feel the drag alone:

    f_xy = [Rᵀ·(−c·|v − w|·(v − w))]_xy,    c = k / m  [1/m]  (nominal: 0.0366)

with f the specific force [m/s², FLU], R the attitude (FLU → ENU) and v the ground velocity [m/s, ENU] of
the twin EKF, w the wind. The filter's state is w, a first-order Gauss–Markov process per axis (σ, τ), updated
at each EKF step with the specific force averaged since the previous step (iterated EKF, χ²-gated, only while
airborne: on the ground the contact pushes too). Jacobian ∂f_xy/∂w = [Rᵀ·c·(|v_a|·I + v_a·v_aᵀ/|v_a|)]_xy:
no information at zero airspeed, where quadratic drag has no slope, so the variance grows there.

Only the horizontal wind is updated; the vertical one is held at its prior (0, σ_vertical). In near-level
flight f_xy sees w_z only through |v_a|, to second order, so w_z trades against the horizontal airspeed's
magnitude: any error in the drag's scale (the nominal c is 5–20 % off) is then explained by a vertical wind
instead. Left free, it ran to −6.8 m/s on a flight whose true vertical wind stayed within ±0.6 m/s, and
took the horizontal estimate 1.5 m/s off with it.

Why not the twin EKF's model-error acceleration b: in this closed loop the real vehicle's velocity integrator
cancels the steady wind force, and the twin (still air) needs no such command, so in steady flight both
accelerate alike and b sees only the part of the wind force that changes faster than the integrator. The
specific force sees the drag itself, as PX4's multirotor drag fusion uses it.

Reported covariance = the filter's + the EKF's velocity covariance (w = v − v_a takes the velocity error one
to one, and that error is slow, so the filter cannot average it away) + the drag model's own error: a relative
error σ_c of c moves |v_a| by ½·σ_c·|v_a| along the airspeed. The vertical wind is seen only through
|v − w|; it is not updated (above), and its variance is the prior's.

Nothing here reads truth; the only vehicle numbers are the nominal ones the caller passes (c).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from pydantic import Field
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from skytwin.core.config import StrictModel
from skytwin.core.errors import FusionError
from skytwin.core.measurements import ImuSample, WindEstimate


class WindFilterOptions(StrictModel):
    """The wind filter's assumptions (1-σ; generic figures, not the simulator's)."""

    horizontal_sigma_m_s: float = Field(5.0, gt=0.0)  #: stationary σ of each horizontal wind component
    vertical_sigma_m_s: float = Field(1.0, gt=0.0)  #: ... of the vertical one (near the ground: small)
    #: "prior": the vertical wind is held at its prior (module docstring); "estimated": f_xy updates it too
    vertical_wind: Literal["prior", "estimated"] = "prior"
    tau_s: float = Field(30.0, gt=0.0)  #: correlation time of the wind the filter follows [s]
    accel_floor_m_s2: float = Field(0.03, ge=0.0)  #: f error beyond white noise (misalignment, vibration)
    drag_relative_sigma: float = Field(0.2, ge=0.0)  #: relative error of the nominal c (C_d, area, mass)
    gate_p: float = Field(0.999, gt=0.5, lt=1.0)  #: χ²₂ gate of each update
    iterations: int = Field(3, ge=1)  #: iterated-EKF relinearisations per update


def drag_specific_force(wind_world, velocity_world, quat_wxyz, drag_per_mass: float) -> np.ndarray:
    """The specific force [m/s², body FLU] of the body drag alone: Rᵀ·(−c·|v − w|·(v − w))."""
    air = np.asarray(velocity_world, dtype=float) - np.asarray(wind_world, dtype=float)
    return _rotation(quat_wxyz).inv().apply(-drag_per_mass * np.linalg.norm(air) * air)


def drag_jacobian(wind_world, velocity_world, quat_wxyz, drag_per_mass: float) -> np.ndarray:
    """∂f/∂w (3×3, body FLU per ENU): Rᵀ·c·(|v_a|·I + v_a·v_aᵀ/|v_a|), zero at zero airspeed."""
    air = np.asarray(velocity_world, dtype=float) - np.asarray(wind_world, dtype=float)
    speed = float(np.linalg.norm(air))
    inner = speed * np.eye(3) + (np.outer(air, air) / speed if speed > 0.0 else 0.0)
    return _rotation(quat_wxyz).as_matrix().T @ (drag_per_mass * inner)


def _rotation(quat_wxyz) -> Rotation:
    w, x, y, z = (float(c) for c in quat_wxyz)
    return Rotation.from_quat([x, y, z, w])


@dataclass
class WindFilter:
    """The filter of the module docstring. `drag_per_mass` c [1/m] is the twin's nominal k/m;
    `accel_noise_density` [m/s²/√Hz] the accelerometer's written white noise. Feed it in time order:
    `add_imu` per sample, `step` per EKF output."""

    drag_per_mass: float
    accel_noise_density: float
    options: WindFilterOptions = field(default_factory=WindFilterOptions)

    def __post_init__(self) -> None:
        if not self.drag_per_mass > 0.0 or not np.isfinite(self.drag_per_mass):
            raise FusionError(f"wind filter: drag per mass must be a finite c > 0 [1/m], got {self.drag_per_mass!r}")
        o = self.options
        self.sigma = np.array([o.horizontal_sigma_m_s] * 2 + [o.vertical_sigma_m_s])
        self.w = np.zeros(3)
        self.P = np.diag(self.sigma ** 2)
        self.t: float | None = None
        self.gate = float(chi2.ppf(o.gate_p, 2))
        self._force_sum = np.zeros(3)
        self._force_n = 0
        self.stats = {"updates": 0, "gated": 0, "grounded": 0, "no_imu": 0}

    def add_imu(self, sample: ImuSample) -> None:
        """Accumulate one specific force [m/s², FLU] for the next step's average."""
        f = np.asarray(sample.accel_m_s2, dtype=float)
        if np.isfinite(f).all():
            self._force_sum += f
            self._force_n += 1

    def step(self, t: float, velocity_world, velocity_covariance, quat_wxyz, airborne: bool) -> WindEstimate:
        """Propagate to `t` [s], update with the average specific force since the last step (if airborne and
        any), and return the estimate with its reported covariance (module docstring). `velocity_world`
        [m/s, ENU] and its 3×3 covariance and `quat_wxyz` (FLU → ENU) are the twin EKF's at `t`."""
        t = float(t)
        if self.t is not None and t < self.t:
            raise FusionError(f"wind filter: time went backwards ({self.t:.6f} → {t:.6f} s)")
        dt = 0.0 if self.t is None else t - self.t
        phi = float(np.exp(-dt / self.options.tau_s))
        self.w = phi * self.w
        self.P = phi * phi * self.P + np.diag(self.sigma ** 2 * (1.0 - phi * phi))
        v = np.asarray(velocity_world, dtype=float)
        if self._force_n == 0:
            self.stats["no_imu"] += 1
        elif not airborne:
            self.stats["grounded"] += 1
        elif dt > 0.0 and np.isfinite(v).all():
            self._update(self._force_sum / self._force_n, dt, v, quat_wxyz)
        self.t = t
        self._force_sum[:] = 0.0
        self._force_n = 0
        return WindEstimate(t, self.w.copy(), self.reported_covariance(v, velocity_covariance))

    def _update(self, f: np.ndarray, dt: float, v: np.ndarray, quat_wxyz) -> None:
        """Iterated EKF on f_xy; gated on the innovation at the prior."""
        o, c = self.options, self.drag_per_mass
        r = self.accel_noise_density ** 2 / dt + o.accel_floor_m_s2 ** 2
        Rm = np.eye(2) * r
        x0, P0 = self.w.copy(), self.P
        x = x0.copy()
        for i in range(o.iterations):
            H = drag_jacobian(x, v, quat_wxyz, c)[:2]
            if o.vertical_wind == "prior":
                H[:, 2] = 0.0  # the vertical wind is held at its prior (module docstring)
            h = drag_specific_force(x, v, quat_wxyz, c)[:2]
            nu = f[:2] - h - H @ (x0 - x)
            S = H @ P0 @ H.T + Rm
            if i == 0 and float(nu @ np.linalg.solve(S, nu)) > self.gate:
                self.stats["gated"] += 1
                return
            K = np.linalg.solve(S, H @ P0).T
            x = x0 + K @ nu
        I_KH = np.eye(3) - K @ H
        self.w = x
        self.P = I_KH @ P0 @ I_KH.T + K @ Rm @ K.T
        self.P = 0.5 * (self.P + self.P.T)
        self.stats["updates"] += 1

    def reported_covariance(self, velocity_world, velocity_covariance) -> np.ndarray:
        """The filter's covariance + the ground velocity's + the drag model's (module docstring) [m²/s²]."""
        cov = self.P.copy()
        pv = np.asarray(velocity_covariance, dtype=float)
        if pv.shape == (3, 3) and np.isfinite(pv).all():
            cov += pv
        v = np.asarray(velocity_world, dtype=float)
        if np.isfinite(v).all():
            air = v - self.w
            cov += (0.5 * self.options.drag_relative_sigma) ** 2 * np.outer(air, air)
        return 0.5 * (cov + cov.T)
