"""Aggregation of fake cell folders holding real-format metrics.json and trajectories, and the outputs."""

from __future__ import annotations

import json

import pytest
from study_helpers import METHODS, write_fake_run

from skytwin.study.aggregate import METRICS, FinishedCell, aggregate
from skytwin.study.report import write_outputs
from skytwin.study.series import error_bands


@pytest.fixture
def cells(tmp_path) -> list[FinishedCell]:
    out = []
    for seed in (1002, 1000, 1001):
        folder = tmp_path / "cells" / "default" / f"seed_{seed}"
        write_fake_run(folder / "run", seed)
        out.append(FinishedCell("default", seed, folder))
    return out


def test_aggregates_and_pairs(cells) -> None:
    aggregates, pairs = aggregate(cells)
    assert set(aggregates) == {"default"} and set(aggregates["default"]) == set(METHODS)
    ate = aggregates["default"]["gps_vo_imu"]["ate_m"]  # 3 × (1 + 0.1 × seed % 7): seeds 1000..1002 → %7 = 6, 0, 1
    assert ate["n"] == 3 and ate["median"] == pytest.approx(3.3)
    assert ate["worst"] == {"seed": 1000, "value": pytest.approx(4.8)}
    assert set(aggregates["default"]["vo_imu"]) == set(METRICS)
    assert aggregates["default"]["vo_imu"]["fault_windows.max_m"]["n"] == 3
    twin = pairs["default"]["gps_vo_imu_twin/gps_vo_imu"]["ate_m"]
    assert twin["n"] == 3 and twin["median_ratio"] == pytest.approx(5 / 3)
    assert set(pairs["default"]) == {"gps_vo_imu_twin/gps_vo_imu", "gps_vo_imu_twin/gps_vo_imu_naive"}


def test_a_method_that_failed_in_flight_is_left_out(cells) -> None:
    """A pose graph that failed in flight is scored on its estimates up to then and marked `failed` in
    metrics.json; those partial scores are not averaged with the full flights'."""
    path = cells[0].run / "metrics.json"
    metrics = json.loads(path.read_text())
    metrics["methods"]["gps_vo_imu"]["failed"] = "t=237.56 s: pose graph: ISAM2 update failed"
    path.write_text(json.dumps(metrics))
    aggregates, pairs = aggregate(cells)
    assert aggregates["default"]["gps_vo_imu"]["ate_m"]["n"] == 2
    assert aggregates["default"]["gps_vo_imu_naive"]["ate_m"]["n"] == 3
    assert pairs["default"]["gps_vo_imu_twin/gps_vo_imu"]["ate_m"]["n"] == 2


def test_order_does_not_matter(cells) -> None:
    assert aggregate(cells) == aggregate(list(reversed(cells)))


def test_error_bands(cells) -> None:
    bands = error_bands(cells)
    assert set(bands) == set(METHODS)
    assert bands["gps_imu"].median[5] == pytest.approx(0.2)  # a constant 0.2 m east offset
    assert bands["vo_imu"].n == 3


def test_outputs(cells, tmp_path) -> None:
    aggregates, pairs = aggregate(cells)
    document = {"format": "skytwin-study/1", "spec": {"name": "t", "description": ""}, "spec_source": "t.yaml",
                "commit": "unknown", "tuning_seeds": True, "seeds": [1000, 1001, 1002, 1003],
                "cells": [{"scenario": "default", "seed": s, "status": "finished", "wall_s": 1.0, "attempts": 1,
                           "path": f"cells/default/seed_{s}", "error": None} for s in (1000, 1001, 1002)]
                + [{"scenario": "default", "seed": 1003, "status": "failed", "wall_s": None, "attempts": 2,
                    "path": None, "error": "StudyError: default/seed_1003: skytwin run exited 2: boom"}],
                "aggregates": aggregates, "paired": pairs}
    write_outputs(tmp_path, document, cells)
    doc = json.loads((tmp_path / "study.json").read_text())
    assert doc["aggregates"]["default"]["gps_vo_imu"]["ate_m"]["n"] == 3
    md = (tmp_path / "study.md").read_text()
    assert "tuning seeds: **yes" in md and "| default | 1003 | failed | 2 |" in md and "boom" in md
    # a metric with no pair (the lifecycle: only the twin EKF has one) is named once, not a row of n/a
    assert "| lifecycle.alarms | 0 |" not in md and "Not paired on these flights: " in md
    assert "over-confident by design" in md
    assert "lifecycle.alarms" in md.split("Not paired on these flights: ")[1].splitlines()[0]
    page = (tmp_path / "study.html").read_text()
    assert page.count("data:image/png;base64,") == 2 and "boom" in page and "<table>" in page
    with pytest.raises(Exception, match="--force"):
        write_outputs(tmp_path, document, cells)
