"""benchmarks/study_compare.py: two study folders paired seed by seed, per-method and top-level metrics."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("study_compare", ROOT / "benchmarks" / "study_compare.py")
study_compare = importlib.util.module_from_spec(spec)
spec.loader.exec_module(study_compare)


def _study(root: Path, ates: dict[int, float], twin_1s: float) -> Path:
    for seed, ate in ates.items():
        run = root / "cells" / "paper" / f"seed_{seed}" / "run"
        run.mkdir(parents=True)
        document = {"methods": {"gps_vo_imu_twin": {"ate_m": ate, "fault_windows": {"max_m": 2 * ate}}},
                    "prediction": {"1.0": {"twin": twin_1s, "setpoint": 0.25}}}
        (run / "metrics.json").write_text(json.dumps(document))
    return root


def test_only_common_seeds_are_paired_and_top_level_metrics_are_read(tmp_path, monkeypatch, capsys) -> None:
    old = _study(tmp_path / "old", {1: 2.0, 2: 4.0, 3: 3.0}, 0.2)
    new = _study(tmp_path / "new", {1: 1.0, 2: 2.0, 4: 9.0}, 0.1)
    monkeypatch.setattr("sys.argv", ["study_compare", str(old), str(new), "--methods", "gps_vo_imu_twin",
                                     "--metrics", "ate_m,fault_windows.max_m"])
    assert study_compare.main() == 0
    out = capsys.readouterr().out
    assert "2 cells in both; only in the old: 1, only in the new: 1" in out
    assert "| paper | gps_vo_imu_twin | ate_m | 2 | 3.000 | 1.500 | 0.50 |" in out
    assert "| paper | gps_vo_imu_twin | fault_windows.max_m | 2 | 6.000 | 3.000 | 0.50 |" in out
    assert "| paper | — | prediction.1.0.twin | 2 | 0.200 | 0.100 | 0.50 |" in out
    assert "prediction.3.0.twin" not in out  # absent on both sides: no row


def test_no_common_cell_is_an_error(tmp_path, monkeypatch, capsys) -> None:
    old = _study(tmp_path / "old", {1: 2.0}, 0.2)
    new = _study(tmp_path / "new", {2: 2.0}, 0.2)
    monkeypatch.setattr("sys.argv", ["study_compare", str(old), str(new)])
    assert study_compare.main() == 2
    assert "no scenario and seed finished in both" in capsys.readouterr().err
