"""benchmarks/twin_resync.py's increment score: a twin that predicts the truth errs by nothing, a twin that
predicts no change errs by the true change (what constant velocity does)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from skytwin.core.measurements import PoseEstimate

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("twin_resync", ROOT / "benchmarks" / "twin_resync.py")
twin_resync = importlib.util.module_from_spec(spec)
spec.loader.exec_module(twin_resync)


def _truth(run: Path) -> None:
    """A body accelerating east at 1 m/s² while turning at 0.5 rad/s, at 100 Hz over 20 s."""
    folder = run / "dataset" / "mav0" / "state_groundtruth_estimate0"
    folder.mkdir(parents=True)
    rows = []
    for k in range(2001):
        t = 0.01 * k
        yaw = 0.5 * t
        rows.append([int(round(t * 1e9)), 0.5 * t * t, 0.0, 5.0, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2),
                     t, 0.0, 0.0, *[0.0] * 6])
    np.savetxt(folder / "data.csv", np.array(rows), delimiter=",", fmt="%.9g")


def _pose(t: float, velocity_east: float, yaw: float) -> PoseEstimate:
    return PoseEstimate(t, np.zeros(3), np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]), np.eye(6),
                        np.array([velocity_east, 0.0, 0.0]))


def test_a_perfect_twin_errs_by_nothing_and_a_still_one_by_the_true_change(tmp_path: Path) -> None:
    _truth(tmp_path)
    times = np.arange(6.0, 18.0, 0.1)
    perfect = [(None, (_pose(t + 0.1, t + 0.1, 0.5 * (t + 0.1)), _pose(t, t, 0.5 * t)), None, None, ())
               for t in times]
    still = [(None, (_pose(t + 0.1, t, 0.5 * t), _pose(t, t, 0.5 * t)), None, None, ()) for t in times]
    good, bad = twin_resync.increment_skill(perfect, tmp_path), twin_resync.increment_skill(still, tmp_path)
    assert good["dv_error_m_s"] == pytest.approx(0.0, abs=1e-6)
    assert good["turn_deg"] == pytest.approx(np.degrees(0.05), rel=1e-3) == good["true_turn_deg"]
    assert bad["dv_error_m_s"] == pytest.approx(0.1, rel=1e-3) == bad["dv_true_m_s"]
    assert bad["turn_deg"] == pytest.approx(0.0, abs=1e-6)
    early = [(None, (_pose(1.1, 0.0, 0.0), _pose(1.0, 0.0, 0.0)), None, None, ())]  # before 5 s: not scored
    assert np.isnan(twin_resync.increment_skill(early, tmp_path)["dv_error_m_s"])
