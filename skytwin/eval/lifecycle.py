"""The twin EKF's fault lifecycle, scored from its decisions file (`NAME.decisions.csv`).

A fault must end: after each `gps0/faults.csv` window the filter has to trust its position measurements
again, and on a fault-free flight it should hold rarely and briefly. From the per-step decisions:
- `alarms`: drift alarms raised;
- `hold_s_max`, `hold_fraction`: the longest position fault [s] and the share of the steps spent in one;
- `accepted_after_s`: per fault window, the time [s] from its end to the first position measurement used
  again (None if never, within the flight); `accepted_after_max_s` the worst of them, and `never_accepted`.
The position accuracy after each window is `after_faults_rmse_m` in `skytwin.eval.evaluate`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from skytwin.core.errors import EvalError

#: decisions that put a position measurement into the state
ACCEPTED = ("used", "recovered", "position_reset")
#: seconds after a fault window's end over which `after_faults_rmse_m` is taken
AFTER_FAULT_SPAN_S = (30.0, 60.0)


def read_decisions(path: str | Path) -> tuple[np.ndarray, list[str], np.ndarray]:
    """(t [s], decision per step, fault flag per step) from a decisions CSV (header line first)."""
    t, decisions, fault = [], [], []
    lines = Path(path).read_text().splitlines()
    for number, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        try:
            t.append(int(cells[0]) * 1e-9)
            decisions.append(cells[1])
            fault.append(cells[7] == "1")
        except (IndexError, ValueError):
            raise EvalError(f"{path}: line {number}: not a decisions row ({line[:60]!r})") from None
    return np.array(t), decisions, np.array(fault, dtype=bool)


def lifecycle_metrics(t: np.ndarray, decisions: list[str], fault: np.ndarray,
                      windows: list[tuple[float, float]]) -> dict[str, Any]:
    """The lifecycle figures of the module docstring from per-step decisions."""
    holds, start = [], None
    for ti, f in zip(t, fault, strict=True):
        if f and start is None:
            start = ti
        elif not f and start is not None:
            holds.append(ti - start)
            start = None
    if start is not None and len(t):
        holds.append(t[-1] - start)
    accepted = np.array([d in ACCEPTED for d in decisions], dtype=bool)
    after, bound = [], []
    for _start, end in windows:
        later = np.flatnonzero(accepted & (t >= end))
        after.append(round(float(t[later[0]] - end), 3) if len(later) else None)
        bound.append(after[-1] if len(later) else max(float(t[-1]) - end, 0.0) if len(t) else 0.0)
    return {"alarms": int(sum(d == "drift_alarm" for d in decisions)),
            "hold_s_max": round(float(max(holds, default=0.0)), 3),
            "hold_fraction": round(float(fault.mean()), 4) if len(fault) else None,
            "accepted_after_s": after,
            #: the worst window (a window never followed by an accepted measurement counts to the flight's end)
            "accepted_after_max_s": round(max(bound), 3) if bound else None,
            "never_accepted": sum(a is None for a in after)}


def after_windows(windows: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """[end + 30 s, end + 60 s) after each fault window, less any time inside a window."""
    lo, hi = AFTER_FAULT_SPAN_S
    return [(end + lo, end + hi) for _start, end in windows]
