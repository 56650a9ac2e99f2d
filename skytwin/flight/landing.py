"""Contact with the ground, as the vehicle itself can tell it: a touch-down at the end of the mission (when the
wind filter stops reading the drag) and a ground strike in flight (reported, and a height measurement for
the twin EKF).

Touch-down. The wind filter may read the drag while airborne by the EKF's height and not on the ground.

The EKF's height alone is not enough at the end of a flight: it can sit 0.5-1 m above a body that has touched
down (the barometer's bias), and the contact forces then read as a gust of several m/s (a `default` flight:
-7 m/s east in the last 5 s). The touch-down is what a multicopter's land detector sees: the mission commands
a descent near the pad, and the EKF's vertical velocity stops following it (the ground stops the body; on the
flight above it went from -0.5 to +0.1 m/s in one step). From then on the vehicle is on the ground until the
mission commands a climb. Inputs are the autopilot's own: its setpoint and its EKF; no truth.

Ground strike. An impact shows in the accelerometer as a deviation from the specific force's recent mean that
free flight never produces: over 240 s of a `paper` flight the largest deviation from the 0.1-s mean was
0.8 m/s², a touch-down at 0.5 m/s gives 14 m/s², and a strike at flying speed 58-78 m/s². A shock above
STRIKE_M_S2 outside the final descent is a ground (or obstacle) strike: what an EKF whose height is metres too
high (a barometer drifting 3 m) flies the vehicle into. The loop reports it and hands it to the twin EKF as a
height measurement (`GroundContact`: the body is on the ground, the flat playground's at the pad's height). If
it was an obstacle above the ground instead, the EKF's height goes too low and the vehicle climbs: the error
is then on the safe side.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skytwin.core.measurements import Setpoint

AIRBORNE_ABOVE_PAD_M = 0.5  #: the filter reads the drag only with the EKF's height this far above the pad [m]
LANDING_ZONE_M = 2.0  #: a touch-down is looked for while the setpoint is this close above the pad [m]
DESCENT_COMMAND_M_S = 0.2  #: a setpoint vertical speed beyond this is a commanded descent (or climb) [m/s]
STOPPED_FRACTION = 0.3  #: descending slower than this share of the command = stopped by the ground


@dataclass
class TouchdownDetector:
    """Feed it the latest setpoint and the EKF's height and vertical velocity at each EKF output, in time
    order; `airborne` says whether the wind filter may update there. `pad_height_m` [m, ENU]."""

    pad_height_m: float
    on_ground: bool = False  #: latched at a touch-down, cleared by a commanded climb
    touchdowns: int = 0

    def airborne(self, setpoint: Setpoint | None, ekf_height_m: float, ekf_vertical_m_s: float) -> bool:
        if setpoint is None:
            return False
        commanded = float(setpoint.velocity_world[2])
        if commanded > DESCENT_COMMAND_M_S:
            self.on_ground = False
        elif (not self.on_ground and commanded < -DESCENT_COMMAND_M_S
              and float(setpoint.position_world[2]) - self.pad_height_m < LANDING_ZONE_M
              and np.isfinite(ekf_vertical_m_s) and ekf_vertical_m_s > STOPPED_FRACTION * commanded):
            self.on_ground = True
            self.touchdowns += 1
        return not self.on_ground and ekf_height_m - self.pad_height_m >= AIRBORNE_ABOVE_PAD_M

    def near_ground(self, setpoint: Setpoint | None) -> bool:
        """Whether contact with the ground is expected: no setpoint yet, on the ground, or the setpoint within
        LANDING_ZONE_M of the pad (take-off and the final descent)."""
        return (setpoint is None or self.on_ground
                or float(setpoint.position_world[2]) - self.pad_height_m < LANDING_ZONE_M)


STRIKE_M_S2 = 20.0  #: a specific-force deviation from its recent mean beyond this [m/s²] is an impact
STRIKE_MEAN_S = 0.1  #: the recent mean's span [s]
STRIKE_HOLDOFF_S = 2.0  #: shocks within this of a strike [s] are its bounces, not new strikes


@dataclass
class GroundStrike:
    """One strike: time [s], the shock [m/s², the largest deviation], the EKF's height above the pad then [m]."""

    t: float
    shock_m_s2: float
    ekf_height_m: float


@dataclass
class StrikeDetector:
    """Feed it every IMU specific force [m/s², FLU] with `add`; `strikes` lists those outside the final descent."""

    strikes: list = field(default_factory=list)
    _recent: list = field(default_factory=list)  #: (t, f) of the last STRIKE_MEAN_S

    def add(self, t: float, specific_force, landing: bool, ekf_height_m: float) -> GroundStrike | None:
        """One sample at `t` [s]; `landing`: the vehicle is on its final descent or on the ground (no strike
        counts then); `ekf_height_m` the EKF's latest height above the pad [m]. Returns a new strike or None."""
        f = np.asarray(specific_force, dtype=float)
        if not np.isfinite(f).all():
            return None
        self._recent = [(ti, fi) for ti, fi in self._recent if ti > t - STRIKE_MEAN_S]
        shock = float(np.abs(f - np.mean([fi for _, fi in self._recent], axis=0)).max()) if self._recent else 0.0
        self._recent.append((t, f))
        if shock <= STRIKE_M_S2 or landing:
            return None
        if self.strikes and t - self.strikes[-1].t < STRIKE_HOLDOFF_S:
            return None
        strike = GroundStrike(float(t), shock, float(ekf_height_m))
        self.strikes.append(strike)
        return strike
