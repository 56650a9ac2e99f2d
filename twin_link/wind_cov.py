"""The wind estimate on the wire: MAVLink WIND_COV #231 (NED at this boundary only, via `twin_link.frames`).

WIND_COV carries no covariance despite its name; its fields, as the common dialect defines them:
- `wind_x`, `wind_y`, `wind_z` [m/s]: the wind towards north, east and down (ENU (e, n, u) → NED (n, e, −u));
- `var_horiz`, `var_vert` [m/s]: the wind's *variability*, 1-σ of the 1-Hz wind estimate, here over the last
  `VARIABILITY_WINDOW` estimates sent on this stream (0 for the first: one sample has no spread);
- `horiz_accuracy`, `vert_accuracy` [m/s]: the estimate's own 1-σ, √((var_e + var_n)/2) and √var_u;
- `wind_alt` [m]: the height the estimate is for: the ENU origin's altitude (gps0/sensor.yaml `origin`, above
  the WGS-84 ellipsoid; skytwin has no geoid model, and MAVLink asks for MSL, which differs from it by the local
  geoid undulation) plus the estimate's ENU up.
Every field is a finite number (the sender refuses a non-finite estimate or altitude).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from skytwin.core.errors import LinkError
from skytwin.core.measurements import WindEstimate
from skytwin.twin_link import codec, frames
from skytwin.twin_link.mav import mavlink

VARIABILITY_WINDOW = 30  #: estimates (30 s at 1 Hz) behind `var_horiz` / `var_vert`


def wind_cov(est: WindEstimate, altitude_m: float, variability_horizontal_m_s: float = 0.0,
             variability_vertical_m_s: float = 0.0):
    """WIND_COV from an ENU estimate at `altitude_m` [m] (module docstring); LinkError for a non-finite field."""
    w_ned = frames.enu_to_ned(est.wind_world)
    var = est.variance
    fields = {"wind": w_ned, "variance": var, "wind_alt": altitude_m,
              "variability": (variability_horizontal_m_s, variability_vertical_m_s)}
    for name, value in fields.items():
        if not np.isfinite(np.asarray(value, dtype=float)).all():
            raise LinkError(f"WIND_COV at t={est.t!r} s: {name} {np.asarray(value).tolist()} is not finite")
    return mavlink.MAVLink_wind_cov_message(
        time_usec=codec.t_to_usec(est.t), wind_x=float(w_ned[0]), wind_y=float(w_ned[1]), wind_z=float(w_ned[2]),
        var_horiz=float(variability_horizontal_m_s), var_vert=float(variability_vertical_m_s),
        wind_alt=float(altitude_m), horiz_accuracy=float(math.sqrt(max(0.0, (var[0] + var[1]) / 2.0))),
        vert_accuracy=float(math.sqrt(max(0.0, var[2]))))


def wind_from_wind_cov(msg, time_offset_s: float = 0.0) -> WindEstimate:
    """WIND_COV back to an ENU `WindEstimate` (variance horiz_accuracy² east and north, vert_accuracy² up)."""
    w = np.array([msg.wind_x, msg.wind_y, msg.wind_z], dtype=float)
    if not np.isfinite(w).all():
        raise LinkError(f"WIND_COV from system {msg.get_srcSystem()} at time_usec {msg.time_usec}: wind {w.tolist()} "
                        "is not finite")
    h, v = float(msg.horiz_accuracy) ** 2, float(msg.vert_accuracy) ** 2
    return WindEstimate(msg.time_usec * 1e-6 + time_offset_s, frames.ned_to_enu(w), np.diag([h, h, v]))


class WindCovStream:
    """The WIND_COV messages of one sender: it keeps the estimates it sent for the variability fields."""

    def __init__(self, window: int = VARIABILITY_WINDOW) -> None:
        self.sent: deque[np.ndarray] = deque(maxlen=window)

    def message(self, est: WindEstimate, altitude_m: float):
        """The WIND_COV of `est` at `altitude_m` [m], with the variability over the recent estimates and it."""
        recent = np.array([*self.sent, np.asarray(est.wind_world, dtype=float)])
        spread = recent.std(axis=0) if len(recent) > 1 else np.zeros(3)
        msg = wind_cov(est, altitude_m, float(np.sqrt((spread[0] ** 2 + spread[1] ** 2) / 2.0)), float(spread[2]))
        self.sent.append(np.asarray(est.wind_world, dtype=float))
        return msg
