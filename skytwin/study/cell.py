"""One study cell = one `skytwin run` subprocess, run in a worker (a local process or a Ray worker).

`run_cell(job)` writes the cell's scenario to `OUT/.work/LABEL.seed_N.attemptK/scenario.yaml`, runs
`python -m skytwin.app.cli run --scenario that --seed N --out STAGING/run --no-progress FLAGS` with its
output in `STAGING/run.log`, and renames the staging folder to `OUT/cells/LABEL/seed_N` only when the run
exited 0 with a metrics.json. A failed, interrupted or killed cell leaves nothing in `cells/` (a failed
attempt's log is kept in `OUT/logs/`). The run is asked to die with its worker (Linux parent-death
signal), so a killed worker leaves no orphan writing; the run's twin process stops by itself after 60 s
without a message.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skytwin.core.errors import StudyError

STAGING_DIR = ".work"
CELLS_DIR = "cells"
LOG_NAME = "run.log"
LOGS_DIR = "logs"  # the run.log of each failed attempt, kept for the failure table


@dataclass(frozen=True)
class CellJob:
    """What a worker needs: the study folder, the cell's plan (`CellPlan.model_dump(mode="json")`), the
    attempt (1-based) and the wall-time bound of one attempt [s] (None = none)."""

    out_root: str
    plan: dict[str, Any]
    attempt: int = 1
    timeout_s: float | None = None


def cell_folder(root: Path, label: str, seed: int) -> Path:
    return root / CELLS_DIR / label / f"seed_{seed}"


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def _error_text(log: Path) -> str:
    """The run's own error message (its `error:` line and the lines after it, joined), else its last line."""
    try:
        lines = [line.strip() for line in log.read_text(errors="replace").splitlines() if line.strip()]
    except OSError:
        return "no log"
    for k in range(len(lines) - 1, -1, -1):
        if "error:" in lines[k].lower():
            return "; ".join(lines[k:k + 6])[:500]
    return lines[-1][-300:] if lines else "no output"


def _keep_log(root: Path, staging: Path, label: str, seed: int, attempt: int) -> None:
    try:
        (root / LOGS_DIR).mkdir(exist_ok=True)
        shutil.copyfile(staging / LOG_NAME, root / LOGS_DIR / f"{label}.seed_{seed}.attempt{attempt}.log")
    except OSError:
        pass


def run_cell(job: CellJob) -> dict[str, Any]:
    """Run one cell and commit it to `OUT/cells/LABEL/seed_N`; returns its wall time [s] and worker."""
    from skytwin.io.sensor_yaml import dump_yaml
    from skytwin.study.spec import CellPlan

    t0 = time.perf_counter()
    plan = CellPlan.model_validate(job.plan)
    root = Path(job.out_root)
    final = cell_folder(root, plan.label, plan.seed)
    staging = root / STAGING_DIR / f"{plan.label}.seed_{plan.seed}.attempt{job.attempt}"
    if final.exists():
        raise StudyError(f"{final}: already exists; a study never overwrites a finished cell")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    try:
        scenario_path = staging / "scenario.yaml"
        scenario_path.write_text(dump_yaml(plan.scenario), encoding="utf-8")
        argv = [sys.executable, "-m", "skytwin.app.cli", "run", "--scenario", str(scenario_path),
                "--seed", str(plan.seed), "--out", str(staging / "run"), "--no-progress", *plan.flags.argv()]
        with open(staging / LOG_NAME, "w", encoding="utf-8") as log:
            try:
                # cwd = the staging folder: `python -m` puts the cwd first on sys.path, and the run must
                # import this skytwin, not a checkout that happens to be the caller's cwd
                proc = subprocess.run(argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                      cwd=staging, timeout=job.timeout_s, preexec_fn=_die_with_parent,
                                      check=False)
            except subprocess.TimeoutExpired:
                raise StudyError(f"{plan.name}: timed out after {job.timeout_s:g} s") from None
        if proc.returncode != 0:
            raise StudyError(f"{plan.name}: skytwin run exited {proc.returncode}: "
                             f"{_error_text(staging / LOG_NAME)}")
        if not (staging / "run" / "metrics.json").is_file():
            raise StudyError(f"{plan.name}: skytwin run exited 0 without a metrics.json")
        final.parent.mkdir(parents=True, exist_ok=True)
        if final.exists():
            raise StudyError(f"{final}: appeared while running; not overwriting it")
        os.rename(staging, final)
    except BaseException:
        _keep_log(root, staging, plan.label, plan.seed, job.attempt)
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return {"name": plan.name, "wall_s": round(time.perf_counter() - t0, 3),
            "worker": f"{socket.gethostname()}:{os.getpid()}"}
