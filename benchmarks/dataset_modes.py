"""`skytwin run --dataset png` against `--dataset none`, side by side on the same seed in one run, and `none`
with the camera rendering in the flight's own process (the baseline) against in a process of its own (the
default).

For each run: wall time of the whole job and of its flight, the flight's real-time factor (simulated
seconds per wall second), the output's size on disk, and whether the two give the same metrics.json
(less `timing`) and the same trajectories. The machine's cores and load average are printed, since any
other load skews the times.

    .venv/bin/python benchmarks/dataset_modes.py [--scenario default] [--seed 1000] [--duration S] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import time
from pathlib import Path


def folder_bytes(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


#: (label, --dataset, camera in a process of its own)
RUNS = (("png", "png", True), ("none-in-process", "none", False), ("none", "none", True))


def one(scenario: str, seed: int, duration: float | None, label: str, mode: str, camera_process: bool,
        out: Path) -> dict:
    from skytwin.flight.run import RunOptions, run

    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    result = run(RunOptions(scenario=scenario, out=out, duration_s=duration, seed=seed, progress=False,
                            dataset=mode, camera_process=camera_process))
    wall = time.perf_counter() - t0
    simulated = result.metrics["scenario"]["duration_s"]
    flight_s = result.metrics["timing"]["flight_s"]
    return {"run": label, "mode": mode, "camera_process": camera_process, "wall_s": round(wall, 1),
            "flight_s": flight_s,
            "flight_real_time_factor": round(simulated / flight_s, 3), "simulated_s": simulated,
            "disk_mb": round(folder_bytes(out) / 1e6, 1)}


def same_numbers(a: Path, b: Path) -> bool:
    ma, mb = (json.loads((d / "metrics.json").read_text()) for d in (a, b))
    ma.pop("timing"), mb.pop("timing")
    same = ma == mb
    for path in (a / "trajectories").iterdir():
        same &= (b / "trajectories" / path.name).read_bytes() == path.read_bytes()
    return same


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="default")
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--out", default="out/bench_dataset_modes")
    args = parser.parse_args()
    out = Path(args.out)
    print(f"machine: {os.cpu_count()} cores, load average before {os.getloadavg()[0]:.2f}", flush=True)
    rows = [one(args.scenario, args.seed, args.duration, label, mode, process, out / label)
            for label, mode, process in RUNS]
    for row in rows:
        camera = "camera in its own process" if row["camera_process"] else "camera in the flight's process"
        print(f"--dataset {row['mode']:<4} ({camera}): wall {row['wall_s']:6.1f} s, "
              f"flight {row['flight_s']:6.1f} s for "
              f"{row['simulated_s']:g} sim-s (real-time factor {row['flight_real_time_factor']:.2f}), "
              f"{row['disk_mb']:8.1f} MB", flush=True)
    same = all(same_numbers(out / "png", out / label) for label, _, _ in RUNS[1:])
    print(f"same metrics and trajectories: {same}; load average after {os.getloadavg()[0]:.2f}")
    (out / "dataset_modes.json").write_text(json.dumps({"cores": os.cpu_count(), "rows": rows, "same": same},
                                                       indent=2) + "\n")


if __name__ == "__main__":
    main()
