"""Cascade PID: position → velocity → attitude → body rate → mixer → u ∈ [0, 1]⁴.

One class, `CascadeController`, flies the simulated vehicle and, later, the twin. It knows only the
parameters it is given (the nominal ones): mass and inertia for the feed-forward terms, the nominal drag
for drag compensation, and the mixer geometry. Frames: world ENU, body FLU; yaw is ENU (0 = east, CCW).

Loops, all run at `rate_hz` on each `update` call:
1. Position P with velocity feed-forward → velocity setpoint, limited (horizontal, up, down) [m/s].
2. Velocity PID with acceleration feed-forward and nominal drag compensation → acceleration [m/s²];
   the integrator is clamped and frozen while the output saturates (anti-windup).
3. Thrust vector m·(a + g·ẑ), tilt-limited to `max_tilt_deg`, with the setpoint yaw gives the attitude
   setpoint R_d; collective thrust is its projection on the current body z axis.
4. Attitude P on the SO(3) error e_R = ½·vee(R_dᵀR − RᵀR_d), plus the setpoint's yaw rate fed forward
   → body-rate setpoint, limited [rad/s].
5. Rate PID (derivative on measurement, low-pass filtered) → angular acceleration, times the nominal
   inertia plus gyroscopic term → torque; the integrator is frozen while the mixer saturates.
6. Mixer (skytwin.vehicle.mixer) → u.

The paper's behaviour model is a "dual closed-loop cascaded PID" with PWM mixing; this is that cascade
split into its usual four stages (as PX4's multicopter controllers do).
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import Field

from skytwin.core.config import StrictModel
from skytwin.core.errors import VehicleError
from skytwin.core.measurements import Setpoint
from skytwin.vehicle.mixer import Mixer
from skytwin.vehicle.params import VehicleParams
from skytwin.vehicle.state import ControlState

Gain = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Gain3 = tuple[Gain, Gain, Gain]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]


class ControllerOptions(StrictModel):
    """Gains and limits of the cascade (axes x, y, z: world for position/velocity, body for attitude/rate)."""

    rate_hz: Annotated[float, Field(gt=0.0, le=2000.0)] = 400.0
    position_p: Gain3 = (1.0, 1.0, 1.5)  # [1/s]
    max_speed_horizontal_m_s: Positive = 12.0
    max_speed_up_m_s: Positive = 3.0
    max_speed_down_m_s: Positive = 2.0
    velocity_p: Gain3 = (2.5, 2.5, 4.0)  # [1/s]
    velocity_i: Gain3 = (0.8, 0.8, 2.0)  # [1/s²]
    velocity_d: Gain3 = (0.0, 0.0, 0.0)  # [-]
    velocity_integral_limit_m_s2: Positive = 3.0  # |integral term| bound per axis
    max_tilt_deg: Annotated[float, Field(gt=0.0, lt=80.0)] = 45.0
    min_thrust_fraction: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.1  # of m·g, keeps the attitude defined
    drag_compensation: bool = True
    attitude_p: Gain3 = (7.0, 7.0, 3.0)  # [1/s]
    yaw_rate_feedforward: bool = True  # d(yaw setpoint)/dt added to the rate setpoint (steps excluded)
    max_rate_rad_s: tuple[Positive, Positive, Positive] = (3.5, 3.5, 2.0)
    rate_p: Gain3 = (30.0, 30.0, 12.0)  # [1/s]
    rate_i: Gain3 = (20.0, 20.0, 5.0)  # [1/s²]
    rate_d: Gain3 = (0.3, 0.3, 0.0)  # [-]
    rate_integral_limit_rad_s2: Positive = 20.0
    rate_derivative_cutoff_hz: Positive = 40.0


class CascadeController:
    """The cascade PID of the module docstring; `update(state, setpoint)` returns u (4,) in [0, 1].

    `params` are the parameters the controller believes (nominal for the twin and the real vehicle alike).
    Call it every 1/`options.rate_hz` seconds; `reset()` clears the integrators (e.g. when landed).
    """

    def __init__(self, params: VehicleParams, options: ControllerOptions | None = None) -> None:
        self.params = params
        self.options = o = options or ControllerOptions()
        self.dt = 1.0 / o.rate_hz
        self.mixer = Mixer(params)
        self.mass = params.body.mass_kg
        self.g = params.environment.gravity_m_s2
        self.J = tuple(params.body.inertia_kg_m2)
        self._drag_per_mass = params.drag_factor_kg_m / self.mass if o.drag_compensation else 0.0
        self._tan_tilt = math.tan(math.radians(o.max_tilt_deg))
        rc = 1.0 / (2.0 * math.pi * o.rate_derivative_cutoff_hz)
        self._d_alpha = self.dt / (rc + self.dt)
        self.reset()

    def reset(self) -> None:
        """Zero the integrators and derivative memories."""
        self._vel_int = (0.0, 0.0, 0.0)
        self._rate_int = (0.0, 0.0, 0.0)
        self._prev_vel: tuple[float, float, float] | None = None
        self._prev_rate: tuple[float, float, float] | None = None
        self._rate_deriv = (0.0, 0.0, 0.0)
        self._prev_yaw_ref: float | None = None
        self.last_thrust_n = 0.0
        self.last_torque_nm = np.zeros(3)
        self.last_rate_setpoint = np.zeros(3)

    def _velocity_setpoint(self, px: float, py: float, pz: float, prx: float, pry: float, prz: float,
                           vrx: float, vry: float, vrz: float) -> tuple[float, float, float]:
        """Stage 1: position P with velocity feed-forward → the limited velocity setpoint [m/s, world ENU]."""
        o = self.options
        kx, ky, kz = o.position_p
        sx, sy = vrx + kx * (prx - px), vry + ky * (pry - py)
        sz = min(max(vrz + kz * (prz - pz), -o.max_speed_down_m_s), o.max_speed_up_m_s)
        h = math.hypot(sx, sy)
        if h > o.max_speed_horizontal_m_s:
            sx *= o.max_speed_horizontal_m_s / h
            sy *= o.max_speed_horizontal_m_s / h
        return sx, sy, sz

    def trim_to_attitude(self, state: ControlState, p_ref, v_ref, a_ref) -> None:
        """Set the horizontal velocity integrator so that the thrust direction the cascade commands at `state`
        is `state`'s own body z axis (the vertical integrator is kept; each axis is clamped to its limit).

        Why: a controller handed a state from elsewhere (the twin, re-synchronised to the vehicle's estimate)
        inherits the vehicle's tilt, which holds whatever the vehicle's integrators built against its wind and
        its parameter errors. Left with its own integrators, the cascade turns to the tilt it would need itself
        (in still air, closed on another state) within a step; trimmed, it starts from the tilt it was given.
        The velocity derivative term is left out (zero by default; after a re-sync it has no history)."""
        o = self.options
        px, py, pz = state.position_world.tolist()
        vx, vy, vz = state.velocity_world.tolist()
        prx, pry, prz = p_ref
        vrx, vry, vrz = v_ref
        arx, ary, arz = a_ref
        sx, sy, sz = self._velocity_setpoint(px, py, pz, prx, pry, prz, vrx, vry, vrz)
        drag = self._drag_per_mass * math.sqrt(vrx * vrx + vry * vry + vrz * vrz)
        kx, ky, kz = o.velocity_p
        iz = self._vel_int[2]
        fz = arz + kz * (sz - vz) + iz + drag * vrz + self.g
        b3x, b3y, b3z = state.R_world_body[:, 2].tolist()
        if b3z <= 0.0 or fz <= 0.0:  # upside down or commanding a fall: no tilt to match
            return
        scale = fz / b3z  # the thrust (per mass) whose vertical part is the cascade's own
        lim = o.velocity_integral_limit_m_s2
        ix = scale * b3x - (arx + kx * (sx - vx) + drag * vrx)
        iy = scale * b3y - (ary + ky * (sy - vy) + drag * vry)
        self._vel_int = (min(max(ix, -lim), lim), min(max(iy, -lim), lim), iz)

    def update(self, state: ControlState, setpoint: Setpoint) -> np.ndarray:
        """Rotor commands for `setpoint` given `state` (ControlState, see skytwin.vehicle.state)."""
        return self.update_raw(
            state, setpoint.position_world, setpoint.velocity_world, setpoint.acceleration_world, setpoint.yaw_rad
        )

    def update_raw(self, state: ControlState, p_ref, v_ref, a_ref, yaw_ref: float) -> np.ndarray:
        """As `update`, with the setpoint as 3-sequences (world ENU [m, m/s, m/s²]) and yaw [rad].

        Written in plain floats: at 400 Hz the controller must cost tens of microseconds, and numpy's
        per-call overhead on 3-vectors would dominate.
        """
        prx, pry, prz = p_ref
        vrx, vry, vrz = v_ref
        arx, ary, arz = a_ref
        yaw_ref = float(yaw_ref)
        if not math.isfinite(prx + pry + prz + vrx + vry + vrz + arx + ary + arz + yaw_ref):
            raise VehicleError(
                f"setpoint at t={state.t:.4f} s is not finite: position {[prx, pry, prz]}, velocity "
                f"{[vrx, vry, vrz]}, acceleration {[arx, ary, arz]}, yaw {yaw_ref!r}"
            )
        o, dt = self.options, self.dt
        px, py, pz = state.position_world.tolist()
        vx, vy, vz = state.velocity_world.tolist()
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = state.R_world_body.tolist()
        wx, wy, wz = state.angular_velocity_body.tolist()

        # 1. position → velocity setpoint
        sx, sy, sz = self._velocity_setpoint(px, py, pz, prx, pry, prz, vrx, vry, vrz)

        # 2. velocity PID → acceleration (+ feed-forward and nominal drag compensation)
        ex, ey, ez = sx - vx, sy - vy, sz - vz
        qx, qy, qz = self._prev_vel if self._prev_vel is not None else (vx, vy, vz)
        self._prev_vel = (vx, vy, vz)
        drag = self._drag_per_mass * math.sqrt(vrx * vrx + vry * vry + vrz * vrz)
        kx, ky, kz = o.velocity_p
        dx, dy, dz = o.velocity_d
        ix, iy, iz = self._vel_int
        fx = arx + kx * ex + ix - dx * (vx - qx) / dt + drag * vrx
        fy = ary + ky * ey + iy - dy * (vy - qy) / dt + drag * vry
        fz = arz + kz * ez + iz - dz * (vz - qz) / dt + drag * vrz + self.g

        # 3. thrust vector with tilt limit → attitude setpoint and collective thrust
        f_min = o.min_thrust_fraction * self.g
        limited = fz < f_min
        if limited:
            fz = f_min
        fh = math.hypot(fx, fy)
        if fh > fz * self._tan_tilt:
            scale = fz * self._tan_tilt / fh
            fx *= scale
            fy *= scale
            limited = True
        if not limited:  # anti-windup: integrate only while the output is not limited
            lim = o.velocity_integral_limit_m_s2
            kx, ky, kz = o.velocity_i
            self._vel_int = (
                min(max(ix + kx * ex * dt, -lim), lim),
                min(max(iy + ky * ey * dt, -lim), lim),
                min(max(iz + kz * ez * dt, -lim), lim),
            )
        fn = math.sqrt(fx * fx + fy * fy + fz * fz)
        b3x, b3y, b3z = fx / fn, fy / fn, fz / fn
        c, s = math.cos(yaw_ref), math.sin(yaw_ref)
        b2x, b2y, b2z = -b3z * s, b3z * c, b3x * s - b3y * c  # b3 × (cos ψ, sin ψ, 0), normalised
        n2 = math.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
        b2x, b2y, b2z = b2x / n2, b2y / n2, b2z / n2
        b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x
        thrust = max(0.0, self.mass * (fx * r02 + fy * r12 + fz * r22))

        # 4. attitude → body-rate setpoint: E = R_dᵀ·R, e_R = ½·vee(E − Eᵀ)
        e01 = b1x * r01 + b1y * r11 + b1z * r21
        e02 = b1x * r02 + b1y * r12 + b1z * r22
        e10 = b2x * r00 + b2y * r10 + b2z * r20
        e12 = b2x * r02 + b2y * r12 + b2z * r22
        e20 = b3x * r00 + b3y * r10 + b3z * r20
        e21 = b3x * r01 + b3y * r11 + b3z * r21
        kx, ky, kz = o.attitude_p
        mx, my, mz = o.max_rate_rad_s
        ux, uy, uz = -kx * 0.5 * (e21 - e12), -ky * 0.5 * (e02 - e20), -kz * 0.5 * (e10 - e01)
        if o.yaw_rate_feedforward and self._prev_yaw_ref is not None:
            step = (yaw_ref - self._prev_yaw_ref + math.pi) % (2.0 * math.pi) - math.pi
            if abs(step) < mz * dt:  # a smooth yaw profile, not a step: feed its rate forward, in body axes
                rate = step / dt
                ux, uy, uz = ux + rate * r20, uy + rate * r21, uz + rate * r22
        self._prev_yaw_ref = yaw_ref
        ux, uy, uz = min(max(ux, -mx), mx), min(max(uy, -my), my), min(max(uz, -mz), mz)

        # 5. rate PID → torque (derivative on measurement, first-order low-pass)
        ex, ey, ez = ux - wx, uy - wy, uz - wz
        qx, qy, qz = self._prev_rate if self._prev_rate is not None else (wx, wy, wz)
        self._prev_rate = (wx, wy, wz)
        a = self._d_alpha
        gx, gy, gz = self._rate_deriv
        gx += a * ((wx - qx) / dt - gx)
        gy += a * ((wy - qy) / dt - gy)
        gz += a * ((wz - qz) / dt - gz)
        self._rate_deriv = (gx, gy, gz)
        kx, ky, kz = o.rate_p
        dx, dy, dz = o.rate_d
        ix, iy, iz = self._rate_int
        jx, jy, jz = self.J
        torque = (
            jx * (kx * ex + ix - dx * gx) + (jz - jy) * wy * wz,  # J·α + ω × (J·ω)
            jy * (ky * ey + iy - dy * gy) + (jx - jz) * wz * wx,
            jz * (kz * ez + iz - dz * gz) + (jy - jx) * wx * wy,
        )

        # 6. mixer, with anti-windup on the rate integrator
        u = self.mixer.mix(thrust, torque)
        if not self.mixer.saturated:
            lim = o.rate_integral_limit_rad_s2
            kx, ky, kz = o.rate_i
            self._rate_int = (
                min(max(ix + kx * ex * dt, -lim), lim),
                min(max(iy + ky * ey * dt, -lim), lim),
                min(max(iz + kz * ez * dt, -lim), lim),
            )
        self.last_thrust_n, self.last_torque_nm = thrust, torque
        self._last_cols, self.last_rate_setpoint = ((b1x, b1y, b1z), (b2x, b2y, b2z), (b3x, b3y, b3z)), (ux, uy, uz)
        return u

    @property
    def attitude_setpoint(self) -> np.ndarray:
        """The last attitude setpoint R_d (3×3, body FLU → world ENU)."""
        return np.column_stack(self._last_cols) if hasattr(self, "_last_cols") else np.eye(3)
