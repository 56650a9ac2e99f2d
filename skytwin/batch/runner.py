"""`generate_batch`: many varied sequences from one batch spec, on local processes or on Ray, resumable.

    result = generate_batch("assets/batch/example.yaml", "out/batch", executor="ray", address="127.0.0.1:6379")

One task per sequence (`skytwin.batch.task.run_sequence`). The driver alone writes `OUT/manifest.json`
(atomically, under an exclusive lock on the folder), so a rerun knows what finished:
- a sequence the manifest records as finished, from the same plan, whose folder still matches its checksum
  is skipped (never regenerated, never overwritten); a changed folder or a different plan is an error;
- a sequence folder the manifest does not know (the driver died between the worker's commit and the next
  manifest save) is adopted when its own SHA256SUMS verifies and its recorded variation and scenario equal
  the plan; otherwise it is moved aside to `OUT/.stale/` (never deleted) and generated again;
- a failed task is tried again, up to the spec's `max_attempts`, then recorded as failed and reported.
Leftover staging (`OUT/.work/`) of an interrupted run is unfinished by construction and removed.
"""

from __future__ import annotations

import logging
import os
import shutil
import socket
import time
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from skytwin.batch.checksums import verify_checksums
from skytwin.batch.manifest import BatchLock, Manifest
from skytwin.batch.spec import BatchSpec, load_batch_spec
from skytwin.batch.task import STAGING_DIR, SequenceJob, run_sequence
from skytwin.batch.variation import SequencePlan, plan_sequence
from skytwin.core.config import load_yaml
from skytwin.core.errors import BatchError, SkytwinError
from skytwin.core.scenario import Scenario, load_scenario, scenario_from_truth
from skytwin.io.marker import write_marker

log = logging.getLogger(__name__)

STALE_DIR = ".stale"
MANIFEST_SAVE_INTERVAL_S = 2.0  # the manifest is rewritten at most this often while tasks finish (and at the end)
#: CPUs one sequence keeps busy: with the camera, GL + the effects thread + two PNG encoder threads fill two
#: cores (BENCHMARKS.md, "Batch generation": 2 workers on 2 cores are no faster than 1)
CPUS_PER_CAMERA_SEQUENCE = 2


@dataclass
class BatchResult:
    """What a batch run did: sequence names generated, skipped (already finished), failed (name → error),
    wall time [s] and the per-sequence wall times [s] of the generated ones."""

    out: Path
    executor: str
    workers: int
    count: int
    generated: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    retried: int = 0
    wall_s: float = 0.0
    sequence_wall_s: dict[str, float] = field(default_factory=dict)

    @property
    def sequences_per_hour(self) -> float:
        """Generated sequences per wall-clock hour of this run (0 when nothing was generated)."""
        return 3600.0 * len(self.generated) / self.wall_s if self.generated and self.wall_s > 0 else 0.0

    def summary(self) -> str:
        text = (f"{self.out}: {len(self.generated)} generated, {len(self.skipped)} skipped (already finished), "
                f"{len(self.failed)} failed of {self.count} in {self.wall_s:.1f} s on {self.executor} "
                f"({self.sequences_per_hour:.0f} sequences/h)")
        if self.retried:
            text += f"; {self.retried} retried"
        for name, error in sorted(self.failed.items()):
            text += f"\n  FAILED {name}: {error}"
        return text


def _utc_now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def _base_scenario(spec: BatchSpec, base_dir: Path) -> Scenario:
    name = spec.base_scenario
    if name.endswith((".yaml", ".yml")) and not Path(name).is_absolute():
        name = str(base_dir / name)
    return load_scenario(name)


def _variation_record(plan: SequencePlan) -> dict[str, Any]:
    """The part of truth/variation.yaml that must equal the plan (what `run_sequence` writes)."""
    return {"batch_sequence": plan.name, "index": plan.index, "seed": plan.seed, "knobs": plan.knobs,
            "scene": plan.scene.model_dump(mode="json"), "effect_params": plan.effect_params}


def _adoptable(folder: Path, plan: SequencePlan) -> str | None:
    """The tree digest of an unrecorded sequence folder that is complete and made from `plan`, else None."""
    import hashlib

    from skytwin.batch.checksums import SUMS_NAME

    sums = folder / SUMS_NAME
    try:
        digest = "sha256:" + hashlib.sha256(sums.read_bytes()).hexdigest()
        verify_checksums(folder, digest, full=True)
        recorded = load_yaml(folder / "truth" / "variation.yaml")
        scenario = scenario_from_truth(load_yaml(folder / "truth" / "scenario.yaml"), str(folder))
    except (OSError, ValueError, SkytwinError):
        return None
    want = _variation_record(plan)
    if not isinstance(recorded, dict) or {k: recorded.get(k) for k in want} != want or scenario != plan.scenario:
        return None
    return digest


def _move_aside(out: Path, folder: Path) -> Path:
    stale = out / STALE_DIR
    stale.mkdir(exist_ok=True)
    k = 0
    while (target := stale / f"{folder.name}.{k}").exists():
        k += 1
    os.rename(folder, target)
    return target


def _finished_record(plan: SequencePlan, dump: dict[str, Any], outcome: dict[str, Any], attempts: int) -> dict:
    timing = {k: outcome[k] for k in ("wall_s", "generate_wall_s", "real_time_factor", "stages", "worker")
              if k in outcome}
    return {"status": "finished", "index": plan.index, "seed": plan.seed, "duration_s": plan.duration_s,
            "camera": plan.camera, "checksum": outcome["checksum"], "files": outcome.get("files"),
            "bytes": outcome.get("bytes"), "plan": dump,
            "timing": {**timing, "attempts": attempts, "finished_utc": _utc_now()}}


def _prepare_out(out: str | Path) -> Path:
    out = Path(out).absolute()
    if out.exists() and not out.is_dir():
        raise BatchError(f"{out}: exists and is not a directory")
    existed = out.is_dir()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BatchError(f"{out}: cannot create ({error.strerror})") from None
    if not existed:
        write_marker(out, "batch")
    return out


def _triage(plans: list[SequencePlan], manifest: Manifest, out: Path, verify: str,
            result: BatchResult) -> deque[tuple[SequencePlan, dict[str, Any]]]:
    """The sequences still to generate; finished ones are verified and skipped, an unrecorded complete one
    from the same plan is adopted, anything else in the way is moved aside (never deleted)."""
    todo: deque[tuple[SequencePlan, dict[str, Any]]] = deque()
    for plan in plans:
        dump = plan.model_dump(mode="json")
        record = manifest.finished(plan.name)
        folder = out / plan.name
        if record is not None:
            if record.get("plan") != dump:
                raise BatchError(f"{folder}: finished from a different plan (the spec's variation for it "
                                 "changed); use another --out, or move the folder and its manifest away")
            if folder.is_dir():
                verify_checksums(folder, record["checksum"], full=verify == "full")
                result.skipped.append(plan.name)
                continue
            log.warning("%s: recorded as finished but the folder is gone; generating it again", plan.name)
        elif folder.exists():
            digest = _adoptable(folder, plan)
            if digest is not None:
                log.warning("%s: finished but not in the manifest (interrupted run); adopting it", plan.name)
                manifest.sequences[plan.name] = _finished_record(plan, dump, {"checksum": digest}, 0)
                result.skipped.append(plan.name)
                continue
            log.warning("%s: unfinished or foreign folder moved to %s", plan.name, _move_aside(out, folder))
        todo.append((plan, dump))
    return todo


class _Scheduler:
    """Keeps `workers` sequences in flight on an executor, retries failures up to the spec's `max_attempts`,
    records each outcome in the manifest (saved every `MANIFEST_SAVE_INTERVAL_S`)."""

    def __init__(self, spec: BatchSpec, out: Path, manifest: Manifest, result: BatchResult, bar,
                 encode_workers: int, fail_attempts: Mapping[int, int]) -> None:
        self.spec, self.out, self.manifest, self.result, self.bar = spec, out, manifest, result, bar
        self.encode_workers, self.fail_attempts = encode_workers, dict(fail_attempts)
        self.pending: dict[Any, tuple[SequencePlan, dict[str, Any]]] = {}
        self.attempts: dict[str, int] = {}

    def run(self, ex, todo: deque) -> None:
        last_save = time.perf_counter()
        while todo or self.pending:
            while todo and len(self.pending) < ex.workers:
                self._submit(ex, *todo.popleft())
            for handle, outcome, error in ex.wait_any(list(self.pending)):
                plan, dump = self.pending.pop(handle)
                if self._record(plan, dump, outcome, error):
                    todo.append((plan, dump))
            if time.perf_counter() - last_save >= MANIFEST_SAVE_INTERVAL_S:
                self.manifest.save()
                last_save = time.perf_counter()

    def _submit(self, ex, plan: SequencePlan, dump: dict[str, Any]) -> None:
        n = self.attempts[plan.name] = self.attempts.get(plan.name, 0) + 1
        job = SequenceJob(str(self.out), dump, n, fail_after_write=n <= self.fail_attempts.get(plan.index, 0),
                          encode_workers=self.encode_workers)
        self.pending[ex.submit(run_sequence, job)] = (plan, dump)

    def _record(self, plan: SequencePlan, dump: dict[str, Any], outcome, error) -> bool:
        """Record one outcome; True when the sequence is to be tried again."""
        n, result = self.attempts[plan.name], self.result
        if error is None:
            self.manifest.sequences[plan.name] = _finished_record(plan, dump, outcome, n)
            result.generated.append(plan.name)
            result.sequence_wall_s[plan.name] = outcome["wall_s"]
            self.bar.update(1)
            return False
        if n < self.spec.max_attempts:
            log.warning("%s: attempt %d of %d failed (%s: %s); trying again", plan.name, n, self.spec.max_attempts,
                        type(error).__name__, error)
            result.retried += 1
            return True
        message = f"{type(error).__name__}: {error}"
        log.error("%s: failed after %d attempt(s): %s", plan.name, n, message)
        result.failed[plan.name] = message
        self.manifest.sequences[plan.name] = {"status": "failed", "index": plan.index, "seed": plan.seed,
                                              "attempts": n, "error": message, "failed_utc": _utc_now()}
        self.bar.update(1)
        return False


def generate_batch(spec: BatchSpec | str | Path, out: str | Path, *, executor: str = "local",
                   address: str | None = None, workers: int | None = None, verify: str = "full",
                   progress: bool = True, encode_workers: int = 2,
                   fail_attempts: Mapping[int, int] | None = None) -> BatchResult:
    """Generate (or resume) the batch `spec` into `out`; returns a `BatchResult` (failures included).

    `executor` "local" (processes) or "ray" (`address` "auto", "HOST:PORT", or None for a new local
    cluster); `workers` = sequences in flight (None = the CPUs, or the Ray cluster's, divided by
    `CPUS_PER_CAMERA_SEQUENCE` when the camera is on).
    `verify` "full" re-hashes finished sequences before skipping them, "quick" checks their SHA256SUMS
    and file presence only. `fail_attempts` {sequence index: n} makes the first n attempts of that
    sequence fail after writing (a test hook for the retry path; never set it in production).
    """
    wall0 = time.perf_counter()
    if verify not in ("full", "quick"):
        raise BatchError(f"verify must be 'full' or 'quick', got {verify!r}")
    if isinstance(spec, BatchSpec):
        base_dir = Path.cwd()
    else:
        spec, base_dir = load_batch_spec(spec)
    base = _base_scenario(spec, base_dir)
    plans = [plan_sequence(spec, base, i) for i in range(spec.count)]  # validates every sequence up front
    out = _prepare_out(out)
    with BatchLock(out):
        manifest = Manifest.load(out) or Manifest.new(out, spec.model_dump(mode="json"), spec.base_scenario)
        manifest.data["spec"] = spec.model_dump(mode="json")  # a rerun may have grown `count`
        shutil.rmtree(out / STAGING_DIR, ignore_errors=True)
        result = BatchResult(out, executor, 0, spec.count)
        todo = _triage(plans, manifest, out, verify, result)
        _run_todo(spec, out, manifest, result, todo, (executor, address, workers), progress, encode_workers,
                  fail_attempts or {}, wall0)
    log.info("%s", result.summary())
    return result


def _run_todo(spec: BatchSpec, out: Path, manifest: Manifest, result: BatchResult, todo: deque, where: tuple,
              progress: bool, encode_workers: int, fail_attempts: Mapping[int, int], wall0: float) -> None:
    """Generate `todo` on the executor `where` = (kind, address, workers); the run's record goes into the
    manifest whatever happens."""
    from tqdm import tqdm

    from skytwin.batch.executors import make_executor

    executor, address, workers = where
    run: dict[str, Any] = {"started_utc": _utc_now(), "executor": executor, "address": address,
                           "host": socket.gethostname(), "cpu_count": os.cpu_count(),
                           "skipped": len(result.skipped), "to_generate": len(todo)}
    bar = tqdm(total=spec.count, initial=len(result.skipped), unit="seq", desc=spec.name, disable=not progress)
    scheduler = _Scheduler(spec, out, manifest, result, bar, encode_workers, fail_attempts)
    ex = None
    try:
        if todo:
            t_ex = time.perf_counter()
            ex = make_executor(executor, address, workers, cpus_per_task=CPUS_PER_CAMERA_SEQUENCE if spec.camera else 1)
            result.executor, result.workers = ex.describe(), ex.workers
            run.update(workers=ex.workers, executor_start_s=round(time.perf_counter() - t_ex, 3))
            log.info("batch %s: %d to generate, %d already finished, on %s", spec.name, len(todo),
                     len(result.skipped), ex.describe())
            scheduler.run(ex, todo)
    finally:
        bar.close()
        if ex is not None:
            if scheduler.pending:
                ex.cancel(list(scheduler.pending))
            ex.close()
        result.wall_s = time.perf_counter() - wall0
        run.update(finished_utc=_utc_now(), wall_s=round(result.wall_s, 3), generated=len(result.generated),
                   failed=len(result.failed), retried=result.retried,
                   sequences_per_hour=round(result.sequences_per_hour, 2),
                   completed=not todo and not scheduler.pending)
        manifest.data.setdefault("runs", []).append(run)
        manifest.save()
        try:
            (out / STAGING_DIR).rmdir()  # only when empty: nothing unfinished is left behind
        except OSError:
            pass
