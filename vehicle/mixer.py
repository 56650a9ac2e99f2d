"""Mixer: collective thrust [N] and body torques [N·m] (FLU) → rotor commands u ∈ [0, 1]⁴.

Allocation (rotor order 1 FR, 2 BL, 3 FL, 4 BR; f_i = F_max·u_i):
    T  = Σ f_i,   τx = Σ y_i·f_i,   τy = −Σ x_i·f_i,   τz = −Σ s_i·k·f_i
with (x_i, y_i) the hub positions, s_i = +1 for CCW rotors and k = τ_max/F_max. Like PX4's mixer without
"air mode", saturation keeps roll/pitch first, then collective thrust, then yaw: roll/pitch is scaled
down if it alone does not fit in [0, 1], the collective is shifted to make room, and yaw gets only the
headroom left. `saturated` reports whether anything was cut (for the controller's anti-windup).
"""

from __future__ import annotations

import numpy as np

from skytwin.vehicle.params import VehicleParams


class Mixer:
    """Quad-X mixer built from (nominal) parameters."""

    def __init__(self, params: VehicleParams) -> None:
        pos = params.rotor_positions_body_m
        spin = np.array(params.rotor.spin_direction, dtype=float)
        k = params.torque_per_thrust_m
        self.max_thrust_n = params.max_thrust_n
        self.allocation = np.vstack([np.ones(4), pos[:, 1], -pos[:, 0], -spin * k])  # wrench = A · f
        inverse = np.linalg.inv(self.allocation) / self.max_thrust_n  # u = inverse · wrench
        self._rows = [tuple(float(x) for x in row) for row in inverse]  # per rotor: (collective, τx, τy, τz)
        self.saturated = False

    def wrench(self, u: np.ndarray) -> np.ndarray:
        """[T, τx, τy, τz] [N, N·m] produced by commands `u` (steady state, these parameters)."""
        return self.allocation @ (np.asarray(u, dtype=float) * self.max_thrust_n)

    def mix(self, thrust_n: float, torque_body_nm) -> np.ndarray:
        """Rotor commands for collective `thrust_n` [N] and body torque `torque_body_nm` (3,) [N·m], in [0, 1].

        Plain floats, one name per rotor: this runs at the controller rate, where list building would cost
        more than the arithmetic.
        """
        tx, ty, tz = torque_body_nm
        (c0, x0, y0, z0), (c1, x1, y1, z1), (c2, x2, y2, z2), (c3, x3, y3, z3) = self._rows
        saturated = False
        r0, r1, r2, r3 = x0 * tx + y0 * ty, x1 * tx + y1 * ty, x2 * tx + y2 * ty, x3 * tx + y3 * ty
        spread = max(r0, r1, r2, r3) - min(r0, r1, r2, r3)
        if spread > 1.0:
            r0, r1, r2, r3 = r0 / spread, r1 / spread, r2 / spread, r3 / spread
            saturated = True
        u0, u1, u2, u3 = c0 * thrust_n + r0, c1 * thrust_n + r1, c2 * thrust_n + r2, c3 * thrust_n + r3
        high, low = max(u0, u1, u2, u3), min(u0, u1, u2, u3)
        shift = high - 1.0 if high > 1.0 else (low if low < 0.0 else 0.0)
        if shift:
            u0, u1, u2, u3 = u0 - shift, u1 - shift, u2 - shift, u3 - shift
            saturated = True
        # the largest fraction of the yaw demand that keeps every rotor inside [0, 1]
        w0, w1, w2, w3 = z0 * tz, z1 * tz, z2 * tz, z3 * tz
        scale = _yaw_scale(_yaw_scale(_yaw_scale(_yaw_scale(1.0, u0, w0), u1, w1), u2, w2), u3, w3)
        if scale < 1.0:
            scale = max(scale, 0.0)
            saturated = True
        self.saturated = saturated
        return np.array([min(max(u0 + scale * w0, 0.0), 1.0), min(max(u1 + scale * w1, 0.0), 1.0),
                         min(max(u2 + scale * w2, 0.0), 1.0), min(max(u3 + scale * w3, 0.0), 1.0)])


def _yaw_scale(scale: float, u: float, w: float) -> float:
    """`scale` lowered so that one rotor's command `u` plus `scale`·its yaw share `w` stays in [0, 1]."""
    if w > 0.0:
        return min(scale, (1.0 - u) / w)
    if w < 0.0:
        return min(scale, -u / w)
    return scale
