"""`skytwin study smoke` end to end through the CLI: two real `skytwin run` cells (10 s each, both in flight:
about 2 min on 2 shared cores), study.json/md/html, then a rerun that resumes without running anything."""

from __future__ import annotations

import json
import subprocess
import sys
import time

from skytwin.study.aggregate import METRICS

METHODS = {"vo_imu", "gps_imu", "gps_vo_imu", "gps_vo_imu_naive", "gps_vo_imu_twin"}


def test_smoke_study_end_to_end(tmp_path) -> None:
    out = tmp_path / "smoke"
    cmd = [sys.executable, "-m", "skytwin.app.cli", "study", "smoke", "--out", str(out), "--no-progress"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stderr[-3000:]
    print(f"skytwin study smoke: {wall:.0f} s wall")
    doc = json.loads((out / "study.json").read_text())
    assert {"spec", "commit", "cells", "aggregates", "paired", "tuning_seeds"} <= set(doc)
    assert doc["tuning_seeds"] is False and doc["seeds"] == [1000, 1001]
    assert [(c["seed"], c["status"]) for c in doc["cells"]] == [(1000, "finished"), (1001, "finished")]
    assert all(c["wall_s"] > 0 and (out / c["path"] / "run" / "metrics.json").is_file() for c in doc["cells"])
    methods = doc["aggregates"]["default"]
    assert set(methods) == METHODS and set(methods["gps_vo_imu_twin"]) == set(METRICS)
    ate = methods["gps_vo_imu_twin"]["ate_m"]
    assert ate["n"] == 2 and ate["ci95"][0] <= ate["mean"] <= ate["ci95"][1] and ate["worst"]["seed"] in (1000, 1001)
    pair = doc["paired"]["default"]["gps_vo_imu_twin/gps_vo_imu_naive"]["ate_m"]
    assert pair["n"] == 2 and pair["median_ratio"] > 0
    assert (out / "study.html").read_text().count("data:image/png;base64,") == 2
    assert "| default | 1000 | finished |" in (out / "study.md").read_text()
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "0 cells run, 2 skipped" in again.stdout
    assert json.loads((out / "study.json").read_text())["aggregates"] == doc["aggregates"]
