"""Batch-generation benchmark: sequences per hour with local processes and with Ray, 1 and 2 workers.

One spec for every run: the shipped `example` spec (every variation knob on, camera on) cut to
`--count` sequences of `--duration` seconds. Four runs, each into a fresh folder: local ×1, local ×2,
Ray ×1, Ray ×2 — the Ray runs on one cluster started on loopback for the benchmark
(`LoopbackRayCluster`, `--num-cpus` = this machine's cores). Textures are generated before timing.

Reported per run: wall time of `generate_batch` (end to end, including starting the worker pool or
connecting to Ray), sequences per hour, the mean wall time of one sequence inside its worker, and
scaling efficiency = rate(2 workers) / (2 × rate(1 worker)). The machine's load average is printed
because any other load skews every figure. Reproduce with:

    .venv/bin/python benchmarks/batch.py [--count 4] [--duration 3]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from skytwin.batch.ray_cluster import LoopbackRayCluster  # noqa: E402
from skytwin.batch.runner import generate_batch  # noqa: E402
from skytwin.batch.spec import load_batch_spec  # noqa: E402


def run_one(spec, out: Path, executor: str, workers: int, address: str | None = None) -> dict:
    result = generate_batch(spec, out, executor=executor, workers=workers, address=address, progress=False)
    if result.failed or len(result.generated) != spec.count:
        raise SystemExit(f"benchmark run {executor}×{workers} failed: {result.summary()}")
    manifest = json.loads((out / "manifest.json").read_text())
    run = manifest["runs"][-1]
    per_seq = [r["timing"]["wall_s"] for r in manifest["sequences"].values()]
    checksums = {name: r["checksum"] for name, r in manifest["sequences"].items()}
    return {"executor": executor, "workers": workers, "wall_s": result.wall_s,
            "executor_start_s": run.get("executor_start_s", 0.0),
            "per_hour": result.sequences_per_hour, "seq_wall_s": sum(per_seq) / len(per_seq),
            "checksums": checksums}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=4, help="sequences per run")
    parser.add_argument("--duration", type=float, default=3.0, help="seconds per sequence")
    args = parser.parse_args()

    spec, _ = load_batch_spec("example")
    spec = spec.model_copy(update={"count": args.count, "duration_s": args.duration})
    cores = os.cpu_count() or 1
    from skytwin.scene.textures import TEXTURE_SPECS, load_texture

    for seed in spec.variation.appearance.texture_seeds if spec.variation.appearance else [0]:
        for name in TEXTURE_SPECS:
            load_texture(name, seed)  # warm the texture cache outside the timings
    print(f"spec: example, {spec.count} sequences × {spec.duration_s:g} s, camera on, every knob on; "
          f"{cores} cores; load average {os.getloadavg()[0]:.2f} before the runs")
    rows = []
    with tempfile.TemporaryDirectory(prefix="skytwin-bench-batch-") as tmp:
        root = Path(tmp)
        for workers in (1, 2):
            rows.append(run_one(spec, root / f"local{workers}", "local", workers))
        with LoopbackRayCluster(num_cpus=cores) as cluster:
            print(f"ray cluster on {cluster.address}: `ray start` took {cluster.start_s:.1f} s (not in the runs)")
            os.environ.update(cluster.env)  # loopback switch and the cluster's token, before `ray` is imported
            for workers in (1, 2):
                rows.append(run_one(spec, root / f"ray{workers}", "ray", workers, cluster.address))
        load_after = os.getloadavg()[0]
    print("\n| executor | workers | wall [s] | of which executor start [s] | sequences/h | one sequence [s] |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['executor']} | {r['workers']} | {r['wall_s']:.1f} | {r['executor_start_s']:.1f} | "
              f"{r['per_hour']:.0f} | {r['seq_wall_s']:.1f} |")
    for executor in ("local", "ray"):
        one, two = (r for r in rows if r["executor"] == executor)
        print(f"{executor}: scaling efficiency 1 → 2 workers = {two['per_hour'] / (2 * one['per_hour']):.2f} "
              f"(speed-up {two['per_hour'] / one['per_hour']:.2f}×)")
    same = all(r["checksums"] == rows[0]["checksums"] for r in rows)
    print(f"identical dataset checksums across all four runs: {same}; load average after: {load_after:.2f}")
    return 0 if same else 1


if __name__ == "__main__":
    start = time.perf_counter()
    code = main()
    print(f"benchmark wall time {time.perf_counter() - start:.0f} s")
    sys.exit(code)
