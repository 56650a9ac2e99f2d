"""Ground contact (`skytwin.flight.landing`): the wind filter's touch-down detector (the EKF's height, and the
ground seen as a commanded descent the EKF's vertical velocity stops following) and the in-flight strike
detector (an IMU shock no free flight gives)."""

from __future__ import annotations

import numpy as np

from skytwin.core.measurements import Setpoint
from skytwin.flight.landing import AIRBORNE_ABOVE_PAD_M, StrikeDetector, TouchdownDetector

PAD = 0.02


def _setpoint(height: float, vertical: float) -> Setpoint:
    return Setpoint(0.0, np.array([0.0, 0.0, height]), np.array([0.0, 0.0, vertical]), 0.0)


def test_a_touchdown_under_a_biased_ekf_height_closes_the_filter_until_a_climb() -> None:
    detector = TouchdownDetector(PAD)
    assert not detector.airborne(None, 3.0, 0.0)  # no setpoint yet
    assert not detector.airborne(_setpoint(0.5, 1.0), PAD + 0.1, 0.2)  # climbing, still below 0.5 m
    assert detector.airborne(_setpoint(3.0, 1.0), PAD + AIRBORNE_ABOVE_PAD_M + 0.1, 1.0)
    # the start of a descent from altitude: the body lags the command, which is no touch-down
    assert detector.airborne(_setpoint(5.0, -0.3), 5.0, -0.02)
    assert detector.airborne(_setpoint(1.2, -0.5), 1.2, -0.5)  # the final approach, followed
    # the ground stops the body while the EKF's height still reads 0.75 m: on the ground
    assert not detector.airborne(_setpoint(0.85, -0.5), PAD + 0.75, 0.1)
    assert detector.on_ground and detector.touchdowns == 1
    assert not detector.airborne(_setpoint(0.6, -0.5), PAD + 0.75, -0.5)  # latched: no second read
    assert not detector.airborne(_setpoint(0.0, 0.0), PAD + 0.75, 0.0)
    assert detector.airborne(_setpoint(1.0, 1.0), PAD + 1.0, 0.8)  # a commanded climb: flying again
    assert not detector.on_ground and detector.touchdowns == 1


def test_an_impact_in_flight_is_one_strike_and_a_landing_is_none() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 20.0, 0.01)
    force = np.array([0.0, 0.0, 9.81]) + 0.3 * rng.standard_normal((len(t), 3))  # flight vibration
    force[t == 5.0] += [55.0, -20.0, 70.0]  # a strike at flying speed ...
    force[np.isclose(t, 5.5)] += [10.0, 5.0, 25.0]  # ... and its bounce
    force[np.isclose(t, 15.0)] += [8.0, 3.0, 30.0]  # a touch-down, on the final descent
    detector = StrikeDetector()
    for tk, f in zip(t, force, strict=True):
        detector.add(float(tk), f, landing=tk > 14.0, ekf_height_m=3.1)
    assert [(g.t, g.ekf_height_m) for g in detector.strikes] == [(5.0, 3.1)]
    assert detector.strikes[0].shock_m_s2 > 60.0
    assert not TouchdownDetector(PAD).near_ground(_setpoint(3.0, 0.0))
    assert TouchdownDetector(PAD).near_ground(_setpoint(1.0, -0.5)) and TouchdownDetector(PAD).near_ground(None)
