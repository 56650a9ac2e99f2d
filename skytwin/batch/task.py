"""One batch task = one sequence, run in a worker (a local process or a Ray worker).

`run_sequence(job)` builds the sequence's playground variant and camera constants, runs `generate` into a
staging folder (`OUT/.work/NAME.attemptK`, itself written atomically by the dataset writer), adds
`truth/variation.yaml` and `SHA256SUMS`, then renames the staging folder to `OUT/NAME`. Only that last
rename makes a folder that looks finished; on any failure the staging folder is removed. The result is a
small JSON-safe dict for the driver's manifest.
"""

from __future__ import annotations

import os
import shutil
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skytwin.core.errors import BatchError

STAGING_DIR = ".work"


@dataclass(frozen=True)
class SequenceJob:
    """What a worker needs: the batch folder, the plan (`SequencePlan.model_dump(mode="json")`), the attempt
    number (1-based), and `fail_after_write` — a deliberate failure after the dataset is written and before
    the commit, for tests of the retry path only."""

    out_root: str
    plan: dict[str, Any]
    attempt: int = 1
    fail_after_write: bool = False
    encode_workers: int = 2


def run_sequence(job: SequenceJob) -> dict[str, Any]:
    """Generate one sequence and commit it to `OUT/NAME`; returns checksum, sizes and timing."""
    from skytwin.batch.checksums import write_checksums
    from skytwin.batch.variation import SequencePlan, build_variant_playground, effect_params_of
    from skytwin.flight.generate import generate
    from skytwin.io.sensor_yaml import dump_yaml

    t0 = time.perf_counter()
    plan = SequencePlan.model_validate(job.plan)
    root = Path(job.out_root)
    final = root / plan.name
    staging = root / STAGING_DIR / f"{plan.name}.attempt{job.attempt}"
    if final.exists():
        raise BatchError(f"{final}: already exists; a batch never overwrites a sequence folder")
    staging.parent.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(staging, ignore_errors=True)
    try:
        playground = build_variant_playground(plan.scene)  # also the GPS-blocking and MuJoCo world
        result = generate(plan.scenario, staging, camera=plan.camera, progress=False, playground=playground,
                          effect_params=effect_params_of(plan), encode_workers=job.encode_workers)
        variation = {"comment": "batch variation of this sequence (scene and camera settings are not in "
                     "scenario.yaml)", "batch_sequence": plan.name, "index": plan.index, "seed": plan.seed,
                     "knobs": plan.knobs, "scene": plan.scene.model_dump(mode="json"),
                     "effect_params": plan.effect_params}
        (staging / "truth" / "variation.yaml").write_text(dump_yaml(variation), encoding="utf-8")
        if job.fail_after_write:
            raise BatchError(f"{plan.name}: deliberate failure after writing (attempt {job.attempt}; test hook)")
        tree = write_checksums(staging)
        if final.exists():
            raise BatchError(f"{final}: appeared while generating; not overwriting it")
        os.rename(staging, final)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return {"name": plan.name, "checksum": tree.digest, "files": tree.files, "bytes": tree.bytes,
            "wall_s": round(time.perf_counter() - t0, 3), "generate_wall_s": round(result.wall_s, 3),
            "real_time_factor": round(result.real_time_factor, 3),
            "stages": {k: round(v, 3) for k, v in result.stages.items()},
            "worker": f"{socket.gethostname()}:{os.getpid()}"}
