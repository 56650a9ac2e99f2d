"""`run_study`: every cell of a study spec on local processes or Ray, resumable, then study.json/md/html.

    result = run_study("smoke", "out/study", executor="local")

The driver alone writes `OUT/manifest.json` (skytwin.batch.manifest, atomically, under an exclusive lock
on the folder), so a rerun knows what finished:
- a cell recorded as finished from the same plan whose folder still has its metrics.json is never rerun;
  one finished from a different plan (the spec changed) is an error, or with `force` moved to `OUT/.stale/`
  and run again;
- a cell folder the manifest does not know (the driver died between a worker's rename and the next save)
  is adopted when its scenario.yaml is the plan's and its run finished, otherwise moved to `OUT/.stale/`;
- a failed attempt is retried up to the spec's `max_attempts` (a killed worker's cell is just a failed
  attempt); a cell failed in an earlier run is tried again.
Leftover staging (`OUT/.work/`) of an interrupted run is unfinished by construction and removed.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import socket
import subprocess
import time
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from skytwin.batch.manifest import MANIFEST_NAME, BatchLock, Manifest
from skytwin.core.config import load_yaml
from skytwin.core.errors import BatchError, SkytwinError, StudyError
from skytwin.study.aggregate import FinishedCell, aggregate
from skytwin.study.cell import CELLS_DIR, STAGING_DIR, CellJob, cell_folder, run_cell
from skytwin.study.seeds import check_seeds, parse_seeds
from skytwin.study.spec import CellPlan, StudySpec, load_study_spec, plan_cells

log = logging.getLogger(__name__)

STALE_DIR = ".stale"
STUDY_FORMAT = "skytwin-study/1"
#: CPUs one cell is given: a 10-s `skytwin run` uses about one core on average (CPU time ≈ wall time), a 125-s one
#: about 1.5 (its camera renders in a process of its own); 2 cells in flight on 2 cores finished `smoke` in 124 s
#: against 204 s one at a time, and `paper-quick` in 45 min with 1.9 cores busy (BENCHMARKS.md, Studies)
CPUS_PER_CELL = 1
MANIFEST_SAVE_INTERVAL_S = 2.0


@dataclass
class StudyResult:
    """What a study run did: cell names run, skipped (already finished), failed (name → error), wall [s]."""

    out: Path
    executor: str
    count: int
    ran: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    retried: int = 0
    wall_s: float = 0.0
    tuning_seeds: bool = False

    def summary(self) -> str:
        text = (f"{self.out}: {len(self.ran)} cells run, {len(self.skipped)} skipped (already finished), "
                f"{len(self.failed)} failed of {self.count} in {self.wall_s:.1f} s on {self.executor}")
        if self.retried:
            text += f"; {self.retried} retried"
        if self.tuning_seeds:
            text += "; ON TUNING SEEDS"
        for name, error in sorted(self.failed.items()):
            text += f"\n  FAILED {name}: {error}"
        return text + f"\n  {self.out / 'study.html'}"


def _utc_now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def git_commit() -> str:
    """HEAD of the repository skytwin runs from, or "unknown" (an installed copy, no git)."""
    try:
        proc = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True,
                              text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    text = proc.stdout.strip()
    return text if proc.returncode == 0 and len(text) == 40 else "unknown"


def _move_aside(out: Path, folder: Path) -> Path:
    stale = out / STALE_DIR
    stale.mkdir(exist_ok=True)
    k = 0
    while (target := stale / f"{folder.parent.name}.{folder.name}.{k}").exists():
        k += 1
    os.rename(folder, target)
    return target


def _adoptable(folder: Path, plan: CellPlan) -> bool:
    try:
        scenario = load_yaml(folder / "scenario.yaml")
    except SkytwinError:
        return False
    return scenario == plan.scenario and (folder / "run" / "metrics.json").is_file()


def _check_out(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise StudyError(f"--out {out}: exists and is not a directory")
    if out.is_dir() and not (out / MANIFEST_NAME).exists() and any(out.iterdir()) and not force:
        raise StudyError(f"--out {out}: a non-empty folder that is not a study; use another --out or --force")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise StudyError(f"--out {out}: cannot create ({error.strerror})") from None


def _todo(out: Path, manifest: Manifest, plans: list[CellPlan], force: bool, result: StudyResult) -> deque:
    """The cells to run; skips (and adopts) finished ones, moves stale folders aside."""
    todo: deque[CellPlan] = deque()
    for plan in plans:
        folder = cell_folder(out, plan.label, plan.seed)
        record = manifest.finished(plan.name)
        if record is not None and record.get("digest") != plan.digest():
            if not force:
                raise StudyError(f"{folder}: finished from a different plan (the spec's options or scenario "
                                 "changed); use another --out, or --force to set it aside and run it again")
            log.warning("%s: planned differently; moved to %s", plan.name, _move_aside(out, folder)
                        if folder.exists() else "nowhere (gone)")
        elif record is not None and (folder / "run" / "metrics.json").is_file():
            result.skipped.append(plan.name)
            continue
        elif record is None and folder.exists():
            if _adoptable(folder, plan):
                log.warning("%s: finished but not in the manifest (interrupted study); adopting it", plan.name)
                manifest.sequences[plan.name] = {"status": "finished", "label": plan.label, "seed": plan.seed,
                                                 "digest": plan.digest(), "path": _rel(out, folder),
                                                 "wall_s": None, "attempts": 0, "finished_utc": _utc_now()}
                result.skipped.append(plan.name)
                continue
            log.warning("%s: unfinished or foreign folder moved to %s", plan.name, _move_aside(out, folder))
        elif record is not None:
            log.warning("%s: recorded as finished but its folder is gone; running it again", plan.name)
        todo.append(plan)
    return todo


@contextmanager
def _lock(out: Path) -> Iterator[None]:
    """The folder's exclusive lock (skytwin.batch.manifest.BatchLock), with a study's wording when taken."""
    lock = BatchLock(out)
    try:
        lock.__enter__()
    except BatchError as error:
        if "another" in str(error):
            raise StudyError(f"--out {out}: another run is using this folder (it holds {lock.path})") from None
        raise StudyError(str(error)) from None
    try:
        yield
    finally:
        lock.__exit__(None, None, None)


def _rel(out: Path, folder: Path) -> str:
    return str(folder.relative_to(out))


def run_study(spec: str | Path, out: str | Path, *, executor: str = "local", address: str | None = None,
              workers: int | None = None, allow_tuning_seeds: bool = False, force: bool = False,
              progress: bool = True) -> StudyResult:
    """Run (or resume) the study `spec` (a shipped name or a YAML path) into `out`; failed cells are reported
    in the result and the outputs, not raised. `workers` None = the CPUs (or the Ray cluster's)."""
    from tqdm import tqdm

    from skytwin.batch.executors import make_executor
    from skytwin.study.report import write_outputs

    wall0 = time.perf_counter()
    study, base_dir, source = load_study_spec(spec)
    tuning = check_seeds(parse_seeds(study.seeds, "seeds"), allow_tuning_seeds)
    plans = plan_cells(study, base_dir)  # validates every override before anything runs
    out = Path(out).absolute()
    _check_out(out, force)

    with _lock(out):
        manifest = Manifest.load(out) or Manifest.new(out, study.model_dump(mode="json"), "")
        previous = manifest.data.get("spec", {}).get("name")
        if previous != study.name and not force:
            raise StudyError(f"--out {out}: holds study {previous!r}, not {study.name!r}; use another --out, or "
                             "--force to run this study there too")
        manifest.data["spec"] = study.model_dump(mode="json")
        shutil.rmtree(out / STAGING_DIR, ignore_errors=True)
        result = StudyResult(out, executor, len(plans), tuning_seeds=tuning)
        todo = _todo(out, manifest, plans, force, result)
        run: dict[str, Any] = {"started_utc": _utc_now(), "executor": executor, "address": address,
                               "host": socket.gethostname(), "cpu_count": os.cpu_count(),
                               "skipped": len(result.skipped), "to_run": len(todo)}
        commit = git_commit()  # recorded per cell: a resumed study may hold cells run at older commits
        attempts = {plan.name: 0 for plan in todo}
        bar = tqdm(total=len(plans), initial=len(result.skipped), unit="cell", desc=study.name,
                   disable=not progress)
        pending: dict[Any, CellPlan] = {}
        ex = None
        last_save = time.perf_counter()
        completed = False
        try:
            if todo:
                ex = make_executor(executor, address, workers, cpus_per_task=CPUS_PER_CELL)
                result.executor = ex.describe()
                run["workers"] = ex.workers
                log.info("study %s: %d cells to run, %d already finished, on %s", study.name, len(todo),
                         len(result.skipped), ex.describe())
            while todo or pending:
                while todo and len(pending) < ex.workers:
                    plan = todo.popleft()
                    attempts[plan.name] += 1
                    job = CellJob(str(out), plan.model_dump(mode="json"), attempts[plan.name], study.cell_timeout_s)
                    pending[ex.submit(run_cell, job)] = plan
                for handle, outcome, error in ex.wait_any(list(pending)):
                    plan = pending.pop(handle)
                    n = attempts[plan.name]
                    if error is None:
                        manifest.sequences[plan.name] = {
                            "status": "finished", "label": plan.label, "seed": plan.seed, "digest": plan.digest(),
                            "path": _rel(out, cell_folder(out, plan.label, plan.seed)),
                            "wall_s": outcome["wall_s"], "attempts": n, "worker": outcome.get("worker"),
                            "commit": commit, "finished_utc": _utc_now()}
                        result.ran.append(plan.name)
                        bar.set_postfix_str(f"{plan.name} {outcome['wall_s']:.0f} s")
                        log.info("cell %s finished in %.1f s", plan.name, outcome["wall_s"])
                        bar.update(1)
                    elif n < study.max_attempts:
                        log.warning("%s: attempt %d of %d failed (%s: %s); trying again", plan.name, n,
                                    study.max_attempts, type(error).__name__, error)
                        result.retried += 1
                        todo.append(plan)
                    else:
                        message = f"{type(error).__name__}: {error}"
                        log.error("%s: failed after %d attempt(s): %s", plan.name, n, message)
                        result.failed[plan.name] = message
                        manifest.sequences[plan.name] = {"status": "failed", "label": plan.label,
                                                         "seed": plan.seed, "digest": plan.digest(),
                                                         "attempts": n, "error": message,
                                                         "failed_utc": _utc_now()}
                        bar.update(1)
                if time.perf_counter() - last_save >= MANIFEST_SAVE_INTERVAL_S:
                    manifest.save()
                    last_save = time.perf_counter()
            completed = True
        finally:
            bar.close()
            if ex is not None:
                if pending:
                    ex.cancel(list(pending))
                ex.close()
            result.wall_s = time.perf_counter() - wall0
            run.update(finished_utc=_utc_now(), wall_s=round(result.wall_s, 3), ran=len(result.ran),
                       failed=len(result.failed), retried=result.retried, completed=completed)
            manifest.data.setdefault("runs", []).append(run)
            manifest.save()
            try:
                (out / STAGING_DIR).rmdir()
            except OSError:
                pass
        document = study_document(study, source, plans, manifest, tuning)
        write_outputs(out, document, _finished_cells(out, plans, manifest), force=True)
    return result


def _finished_cells(out: Path, plans: list[CellPlan], manifest: Manifest) -> list[FinishedCell]:
    return [FinishedCell(p.label, p.seed, cell_folder(out, p.label, p.seed)) for p in plans
            if manifest.finished(p.name) is not None]


def study_document(study: StudySpec, source: str, plans: list[CellPlan], manifest: Manifest,
                   tuning: bool) -> dict[str, Any]:
    """study.json's content: the spec, the commit, every cell, the aggregates and the paired comparisons."""
    cells = []
    for plan in plans:
        record = manifest.sequences.get(plan.name) or {}
        status = record.get("status", "not run")
        cells.append({"scenario": plan.label, "seed": plan.seed, "status": status,
                      "wall_s": record.get("wall_s"), "attempts": record.get("attempts", 0),
                      "path": f"{CELLS_DIR}/{plan.label}/seed_{plan.seed}" if status == "finished" else None,
                      "error": record.get("error"), "commit": record.get("commit")})
    aggregates, pairs = aggregate(_finished_cells(manifest.folder, plans, manifest))
    return {"format": STUDY_FORMAT, "spec": study.model_dump(mode="json"), "spec_source": source,
            "commit": git_commit(), "tuning_seeds": tuning, "seeds": parse_seeds(study.seeds, "seeds"),
            "generated_utc": _utc_now(), "cells": cells, "aggregates": aggregates, "paired": pairs}


def load_document(out: str | Path) -> dict[str, Any]:
    """A study folder's study.json (NaN read back for null numbers is not attempted: they stay None)."""
    path = Path(out) / "study.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise StudyError(f"{path}: cannot read ({error})") from None
