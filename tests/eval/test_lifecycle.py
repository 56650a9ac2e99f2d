"""The fault-lifecycle figures from a decisions file: holds, alarms, and when measurements are used again."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from skytwin.core.errors import EvalError
from skytwin.eval.lifecycle import after_windows, lifecycle_metrics, read_decisions
from skytwin.fusion.twin_ekf import TwinEkfRecord, records_csv_text


def _records() -> list[TwinEkfRecord]:
    """10 Hz for 100 s: used, an alarm at 20 s, held to 41 s, recovered, then used to the end."""
    out = []
    for k in range(1001):
        t = k * 0.1
        if k == 200:
            out.append(TwinEkfRecord(t, "drift_alarm", fault=True, reason="CUSUM 10.2 > 10"))
        elif 200 < k < 410:
            out.append(TwinEkfRecord(t, "fault_hold", fault=True))
        elif k == 410:
            out.append(TwinEkfRecord(t, "recovered", reason="gate passed 10 times in a row"))
        else:
            out.append(TwinEkfRecord(t, "used" if k % 10 == 0 else "no_fix"))
    return out


def test_lifecycle_from_decisions(tmp_path: Path) -> None:
    path = tmp_path / "gps_vo_imu_twin.decisions.csv"
    path.write_text(records_csv_text(_records()))
    t, decisions, fault = read_decisions(path)
    life = lifecycle_metrics(t, decisions, fault, [(15.0, 35.0), (60.0, 70.0), (99.95, 120.0)])
    assert life["alarms"] == 1
    assert life["hold_s_max"] == pytest.approx(21.0)
    assert life["hold_fraction"] == pytest.approx(210 / 1001, abs=1e-4)
    assert life["accepted_after_s"][0] == pytest.approx(6.0)  # recovered at 41 s, window ended at 35 s
    assert life["accepted_after_s"][1] == pytest.approx(0.0)
    assert life["accepted_after_s"][2] is None and life["never_accepted"] == 1
    assert life["accepted_after_max_s"] == pytest.approx(6.0)


def test_after_windows_span() -> None:
    assert after_windows([(15.0, 45.0), (75.0, 105.0)]) == [(75.0, 105.0), (135.0, 165.0)]
    assert np.isfinite(after_windows([(0.0, 1.0)])[0][0])


def test_damaged_decisions_name_the_line(tmp_path: Path) -> None:
    path = tmp_path / "x.decisions.csv"
    path.write_text("#timestamp [ns],decision\n100,used,1,1,1,1,1,0,1,\nnot-a-time,used\n")
    with pytest.raises(EvalError, match="line 3"):
        read_decisions(path)
