"""The study driver with an in-process executor and a fake cell: resume never reruns a finished cell,
ignores half-written staging, retries a failed (or killed) attempt, and reports failed cells."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest
from study_helpers import InlineExecutor, write_fake_run

import skytwin.batch.executors
import skytwin.study.runner as runner
from skytwin.core.errors import ConfigError, StudyError
from skytwin.io.sensor_yaml import dump_yaml
from skytwin.study.cell import CellJob, cell_folder, run_cell
from skytwin.study.spec import CellPlan


@pytest.fixture
def spec(tmp_path) -> Path:
    path = tmp_path / "spec.yaml"
    path.write_text("name: t\nscenarios: [default]\nseeds: ['1000-1002']\noptions: {duration: 10}\nmax_attempts: 2\n")
    return path


class FakeCells:
    """A stand-in for run_cell: writes a fake run through staging → rename; fails attempts on request."""

    def __init__(self, fail: dict[int, int] | None = None) -> None:
        self.calls: list[tuple[int, int]] = []
        self.fail = fail or {}

    def __call__(self, job: CellJob) -> dict:
        plan = CellPlan.model_validate(job.plan)
        self.calls.append((plan.seed, job.attempt))
        root = Path(job.out_root)
        staging = root / ".work" / f"{plan.label}.seed_{plan.seed}.attempt{job.attempt}"
        staging.mkdir(parents=True)
        (staging / "scenario.yaml").write_text(dump_yaml(plan.scenario))  # as run_cell writes it: YAML, not JSON
        # (PyYAML reads JSON's 4e-06 back as a string)
        write_fake_run(staging / "run", plan.seed)
        if job.attempt <= self.fail.get(plan.seed, 0):
            shutil.rmtree(staging)
            raise StudyError(f"{plan.name}: worker died")
        final = cell_folder(root, plan.label, plan.seed)
        final.parent.mkdir(parents=True, exist_ok=True)
        os.rename(staging, final)
        return {"name": plan.name, "wall_s": 1.0, "worker": "test"}


@pytest.fixture
def inline(monkeypatch):
    monkeypatch.setattr(skytwin.batch.executors, "make_executor", lambda *a, **k: InlineExecutor())
    monkeypatch.setattr(runner, "git_commit", lambda: "unknown")


def test_resume_skips_finished_and_ignores_half_written_staging(spec, tmp_path, monkeypatch, inline) -> None:
    out = tmp_path / "study"
    first = FakeCells(fail={1001: 5})  # seed 1001 fails every attempt
    monkeypatch.setattr(runner, "run_cell", first)
    result = runner.run_study(spec, out, progress=False)
    assert sorted(result.ran) == ["default/seed_1000", "default/seed_1002"]
    assert list(result.failed) == ["default/seed_1001"] and result.retried == 1
    doc = json.loads((out / "study.json").read_text())
    assert [c["status"] for c in doc["cells"]] == ["finished", "failed", "finished"]
    assert "worker died" in doc["cells"][1]["error"] and doc["commit"] == "unknown"
    assert doc["aggregates"]["default"]["gps_vo_imu"]["ate_m"]["n"] == 2
    assert doc["tuning_seeds"] is False
    # a half-written cell of a killed run: staging left behind, and not in the manifest
    half = out / ".work" / "default.seed_1001.attempt1"
    (half / "run").mkdir(parents=True)
    (half / "run" / "metrics.json").write_text("{")
    again = FakeCells()
    monkeypatch.setattr(runner, "run_cell", again)
    result = runner.run_study(spec, out, progress=False)
    assert again.calls == [(1001, 1)]  # only the failed cell; finished cells never rerun
    assert sorted(result.skipped) == ["default/seed_1000", "default/seed_1002"] and not result.failed
    assert not (out / ".work").exists()
    doc = json.loads((out / "study.json").read_text())
    assert [c["status"] for c in doc["cells"]] == ["finished"] * 3
    assert doc["aggregates"]["default"]["gps_vo_imu"]["ate_m"]["n"] == 3


def test_unrecorded_finished_cell_is_adopted_and_changed_plan_refused(spec, tmp_path, monkeypatch, inline) -> None:
    out = tmp_path / "study"
    monkeypatch.setattr(runner, "run_cell", FakeCells())
    runner.run_study(spec, out, progress=False)
    manifest = json.loads((out / "manifest.json").read_text())
    del manifest["sequences"]["default/seed_1002"]  # the driver died before saving this one
    (out / "manifest.json").write_text(json.dumps(manifest))
    fake = FakeCells()
    monkeypatch.setattr(runner, "run_cell", fake)
    result = runner.run_study(spec, out, progress=False)
    assert fake.calls == [] and len(result.skipped) == 3
    spec.write_text(spec.read_text().replace("{duration: 10}", "{duration: 10, twin_ekf.gate_p: 0.99}"))
    with pytest.raises(StudyError, match="different plan"):
        runner.run_study(spec, out, progress=False)
    result = runner.run_study(spec, out, progress=False, force=True)
    assert len(fake.calls) == 3 and len(list((out / ".stale").iterdir())) == 3


def test_tuning_seeds_refused_then_labelled(tmp_path, monkeypatch, inline) -> None:
    spec = tmp_path / "spec.yaml"
    spec.write_text("name: t\nscenarios: [default]\nseeds: [7]\n")
    monkeypatch.setattr(runner, "run_cell", FakeCells())
    with pytest.raises(ConfigError, match="tuning"):
        runner.run_study(spec, tmp_path / "a", progress=False)
    result = runner.run_study(spec, tmp_path / "a", progress=False, allow_tuning_seeds=True)
    assert result.tuning_seeds and "TUNING" in result.summary()
    assert json.loads((tmp_path / "a" / "study.json").read_text())["tuning_seeds"] is True
    assert "tuning seeds: **yes" in (tmp_path / "a" / "study.md").read_text()


def test_foreign_out_refused(spec, tmp_path, inline) -> None:
    out = tmp_path / "busy"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(StudyError, match="not a study"):
        runner.run_study(spec, out, progress=False)


def test_a_folder_in_use_is_refused(spec, tmp_path, monkeypatch, inline) -> None:
    from skytwin.batch.manifest import BatchLock

    out = tmp_path / "busy"
    monkeypatch.setattr(runner, "run_cell", FakeCells())
    runner.run_study(spec, out, progress=False)
    with BatchLock(out), pytest.raises(StudyError, match="another run is using this folder"):
        runner.run_study(spec, out, progress=False)


def test_another_study_in_the_same_folder_refused(spec, tmp_path, monkeypatch, inline) -> None:
    monkeypatch.setattr(runner, "run_cell", FakeCells())
    runner.run_study(spec, tmp_path / "s", progress=False)
    other = tmp_path / "other.yaml"
    other.write_text(spec.read_text().replace("name: t", "name: u"))
    with pytest.raises(StudyError, match="holds study 't'"):
        runner.run_study(other, tmp_path / "s", progress=False)


def test_a_failing_run_leaves_no_cell_and_keeps_its_log(tmp_path) -> None:
    """A real `skytwin run` subprocess that stops at once (a bad twin_ekf field it checks before flying)."""
    from skytwin.core.scenario import load_scenario

    scenario = load_scenario("default").model_dump(mode="json")
    scenario["twin_ekf"] = {"gate_p": 5.0}
    plan = CellPlan(label="default", seed=1000, scenario=scenario, flags={"duration": 1.0})
    with pytest.raises(StudyError, match="exited 2.*gate_p"):
        run_cell(CellJob(str(tmp_path), plan.model_dump(mode="json")))
    assert not (tmp_path / "cells").exists() and not any((tmp_path / ".work").iterdir())
    assert "gate_p" in (tmp_path / "logs" / "default.seed_1000.attempt1.log").read_text()
