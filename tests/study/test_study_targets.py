"""benchmarks/study_targets.py: per-seed target quantities from metrics.json and the CI-upper-bound verdict."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("study_targets", ROOT / "benchmarks" / "study_targets.py")
study_targets = importlib.util.module_from_spec(spec)
spec.loader.exec_module(study_targets)


def _metrics(twin_max: float, naive_max: float) -> dict:
    method = {"fault_windows": {"max_m": 4.0}, "outside_faults_rmse_m": 2.0, "after_faults_rmse_m": 2.0,
              "nees_mean": 3.0}
    return {"methods": {"gps_vo_imu_twin": {**method, "fault_windows": {"max_m": twin_max},
                                            "lifecycle": {"accepted_after_max_s": 9.1, "never_accepted": 0,
                                                          "hold_s_max": 100.0, "alarms": 2}},
                        "gps_vo_imu": method, "gps_vo_imu_naive": {**method, "fault_windows": {"max_m": naive_max}}},
            "prediction": {"1.0": {"twin": 0.2, "setpoint": 0.25, "constant_velocity": 0.5}},
            "wind": {"rmse_h_10s_m_s": 0.4}}


def test_per_seed_ratios_and_missing_values() -> None:
    row = study_targets.per_seed(_metrics(2.0, 10.0))
    assert row["twin/naive inside (max)"] == pytest.approx(0.2)
    assert row["twin/gps_vo_imu inside (max)"] == pytest.approx(0.5)
    assert row["prediction 1.0 s: twin/setpoint"] == pytest.approx(0.8)
    assert row["prediction 3.0 s: twin/setpoint"] is None  # not scored: no verdict from it
    assert row["NEES vo_imu"] is None
    assert row["twin/gps_vo_imu in camera-fault windows (max)"] is None  # no camera faults in this flight


def test_the_camera_fault_windows_are_scored_as_a_paired_ratio() -> None:
    metrics = _metrics(2.0, 10.0)
    metrics["methods"]["gps_vo_imu_twin"]["camera_fault_windows"] = {"max_m": 1.5, "rmse_m": 1.0}
    metrics["methods"]["gps_vo_imu"]["camera_fault_windows"] = {"max_m": 3.0, "rmse_m": 2.5}
    row = study_targets.per_seed(metrics)
    assert row["twin/gps_vo_imu in camera-fault windows (max)"] == pytest.approx(0.5)
    assert row["twin/gps_vo_imu in camera-fault windows (RMSE)"] == pytest.approx(0.4)
    assert study_targets.TARGETS["twin/gps_vo_imu in camera-fault windows (max)"] == (0.5, "≤")


def test_a_target_is_met_only_when_the_whole_ci_is_inside_it(tmp_path: Path) -> None:
    for seed, naive in zip(range(1000, 1005), (10.0, 9.0, 11.0, 10.0, 8.0), strict=True):
        run = tmp_path / "cells" / "paper" / f"seed_{seed}" / "run"
        run.mkdir(parents=True)
        (run / "metrics.json").write_text(json.dumps(_metrics(2.0 + 0.1 * (seed - 1000), naive)))
    text, document = study_targets.tables(study_targets.flights(tmp_path))
    inside = document["paper"]["twin/naive inside (max)"]
    assert inside["n"] == 5 and inside["ci95"][1] <= 0.3
    assert study_targets.verdict(inside, (0.3, "≤")) == "**met**"
    assert study_targets.verdict(inside, (0.2, "≤")) == "not met"
    assert study_targets.verdict({**inside, "n": 2}, (0.3, "≤")) == "too few seeds"
    assert study_targets.verdict(document["paper"]["NEES gps_vo_imu_twin"], ((1.5, 6.0), "in")) == "**met**"
    assert "| twin/naive inside (max) |" in text
