"""When the wind filter may read the drag: airborne by the EKF's height, and not on the ground after a touch-down.

The EKF's height alone is not enough at the end of a flight: it can sit 0.5-1 m above a body that has touched
down (the barometer's bias), and the contact forces then read as a gust of several m/s (a `default` flight:
-7 m/s east in the last 5 s). The touch-down is what a multicopter's land detector sees: the mission commands
a descent near the pad, and the EKF's vertical velocity stops following it (the ground stops the body; on the
flight above it went from -0.5 to +0.1 m/s in one step). From then on the vehicle is on the ground until the
mission commands a climb. Inputs are the autopilot's own: its setpoint and its EKF; no truth.
"""

from __future__ import annotations

from dataclasses import dataclass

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
