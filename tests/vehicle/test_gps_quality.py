"""The receiver's reported eph/epv with `sensor_realism: on`: it moves in open sky and is only an estimate."""

import time

import numpy as np
import pytest

from skytwin.core.config import validate
from skytwin.core.measurements import BodyState
from skytwin.core.scenario import Scenario, load_scenario
from skytwin.vehicle.sensors import SensorSuite
from skytwin.vehicle.sensors.gps import fix_to_enu


def _fixes(realism: str, hours: float, seed: int = 1000):
    data = load_scenario("hover").model_dump()
    data.update(sensor_realism=realism, seed=seed)
    data["gps"]["faults"] = []
    s = validate(Scenario, data, "test")
    gps = SensorSuite.from_scenario(s).gps  # open sky: no buildings
    p = np.array([0.0, 0.0, 5.0])
    out = []
    for k in range(int(hours * 3600)):
        fix = gps.fix(BodyState(float(k), p, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)))
        out.append((fix_to_enu(fix, s.origin) - p, fix.eph_m, fix.epv_m))
    return out


@pytest.mark.heavy
def test_fixes_are_consistent_with_their_reported_eph_over_six_hours():
    """Σ = diag(eph², eph², epv²): the mean NEES of 6 h of GPS-only fixes, faults off, is 3 within [0.8, 1.25]×."""
    fixes = _fixes("on", 6.0)
    nees = np.array([e[0] ** 2 / h**2 + e[1] ** 2 / h**2 + e[2] ** 2 / v**2 for e, h, v in fixes])
    assert 0.8 <= nees.mean() / 3.0 <= 1.25


def test_reported_eph_moves_and_is_only_an_estimate():
    t0 = time.perf_counter()
    fixes = _fixes("on", 1.0)
    assert time.perf_counter() - t0 < 60
    eph = np.array([h for _e, h, _v in fixes])
    assert eph.std() / eph.mean() > 0.1  # it varies in open sky
    # and it is an estimate: the ratio of the true horizontal error to eph is not the unit normal's spread
    ratio = np.array([np.hypot(e[0], e[1]) / h for e, h, _v in fixes])
    assert np.std(np.log(ratio)) > 0.5


def test_older_receiver_reports_a_constant_eph_in_open_sky():
    eph = {round(h, 9) for _e, h, _v in _fixes("off", 0.2)}
    assert len(eph) == 1
