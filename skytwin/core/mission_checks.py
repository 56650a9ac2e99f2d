"""Scenario settings that are valid one by one but make no sense together: a GPS fault or outage window
outside the flight, or a `--duration` longer than the scenario's mission.

Such a run is not wrong, just probably not what was meant (a fault that never fires leaves the fault
metrics empty), so `generate` and `run` warn; with `--strict` they refuse. Times are seconds from the
scenario start.
"""

from __future__ import annotations

import logging

from skytwin.core.errors import ConfigError
from skytwin.core.scenario import Scenario

log = logging.getLogger("skytwin.scenario")


def mission_problems(scenario: Scenario, duration_s: float | None, source: str) -> list[str]:
    """One line per window outside the flown time and per over-long `--duration` (none: an empty list)."""
    problems = []
    if duration_s is not None and duration_s > scenario.duration_s + 1e-9:
        problems.append(f"--duration {duration_s:g} s is longer than {source}'s mission of "
                        f"{scenario.duration_s:g} s")
    flown = scenario.duration_s if duration_s is None else duration_s
    for kind, windows in (("fault", scenario.gps.faults), ("outage", scenario.gps.outages)):
        for index, window in enumerate(windows):
            if window.t_end_s > flown + 1e-9:
                where = "outside" if window.t_start_s >= flown else "partly outside"
                problems.append(f"{source}: gps.{kind}s[{index}] [{window.t_start_s:g}, {window.t_end_s:g}] s lies "
                                f"{where} the flight [0, {flown:g}] s")
    return problems


def check_mission(scenario: Scenario, duration_s: float | None, source: str, strict: bool = False) -> list[str]:
    """Warn about each `mission_problems` line; with `strict`, a ConfigError naming the first instead."""
    problems = mission_problems(scenario, duration_s, source)
    if problems and strict:
        raise ConfigError(f"{problems[0]} (--strict){f'; and {len(problems) - 1} more' if len(problems) > 1 else ''}")
    for line in problems:
        log.warning("%s", line)
    return problems
