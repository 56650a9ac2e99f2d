"""The paper's ordering in ENU: `gps_vo_imu` against the better of its two single-source rivals, per flight.

Reads the finished cells of a `skytwin study` folder (a partial one too: cells still running are skipped)
and, per scenario label, gives each method's ATE in ENU (`ate_m`: no trajectory alignment, so an estimate
placed wrongly in the world counts) and, per seed, the ratio

    gps_vo_imu / min(vo_imu, gps_imu)

with its mean and Student-t 95 % CI over the seeds. The target for `paper` flights is ≤ 0.7. `vo_imu` is
placed in ENU by its 4-DoF fit over the first fixes (as `vo_imu.txt` is written) and scored here in ENU,
unaligned, like the others (its `metrics.json` ATE is SE(3)-aligned, since a VIO's own frame is not ENU);
`gps_imu` and the graph are in ENU by construction and come from `metrics.json`.

    .venv/bin/python benchmarks/ordering.py STUDY_DIR [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

METHODS = ("vo_imu", "gps_imu", "gps_vo_imu")  # vo_imu first: scored here, the others read
TARGET = 0.7


def flights(study: Path) -> dict[str, list[dict]]:
    """{label: [{seed, ate: {method: m}, ratio}]} over the cells whose metrics.json exists, by seed."""
    rows: dict[str, list[dict]] = {}
    for label_dir in sorted(p for p in (study / "cells").iterdir() if p.is_dir()):
        for cell in sorted(label_dir.glob("seed_*"), key=lambda p: int(p.name.split("_")[1])):
            metrics = cell / "run" / "metrics.json"
            if not metrics.exists():
                continue
            methods = json.loads(metrics.read_text())["methods"]
            ate = {m: methods[m]["ate_m"] for m in METHODS[1:] if methods.get(m, {}).get("ate_m") is not None}
            vio = cell / "run" / "trajectories" / "vo_imu.txt"
            if len(ate) < len(METHODS) - 1 or not vio.exists():
                continue
            ate["vo_imu"] = vo_imu_in_enu_ate(cell / "run" / "dataset", vio)
            ratio = ate["gps_vo_imu"] / min(ate["vo_imu"], ate["gps_imu"])
            rows.setdefault(label_dir.name, []).append({"seed": int(cell.name.split("_")[1]), "ate": ate,
                                                        "ratio": ratio})
    return rows


def vo_imu_in_enu_ate(dataset: Path, trajectory: Path) -> float:
    """`vo_imu`'s ATE [m] as written (in ENU by its first-fixes fit), scored unaligned."""
    from skytwin.eval.evaluate import evaluate

    document, _ = evaluate(dataset, [trajectory], frames={"vo_imu": "enu"})
    return document["methods"]["vo_imu"]["ate_m"]


def _mean_ci(seeds: list[int], values: list[float]) -> str:
    from skytwin.study.stats import summarize

    s = summarize(seeds, values)
    lo, hi = s["ci95"]
    return f"{s['mean']:.2f}" if s["n"] < 2 else f"{s['mean']:.2f} [{lo:.2f}, {hi:.2f}]"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("study", help="a `skytwin study` folder (finished or not)")
    parser.add_argument("--json", help="also write the per-flight figures here")
    args = parser.parse_args()
    study = Path(args.study)
    if not (study / "cells").is_dir():
        print(f"ordering: {study / 'cells'}: no such folder (run `skytwin study SPEC --out {study}` first)",
              file=sys.stderr)
        return 2
    rows = flights(study)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    print("\n| scenario | seed | vo_imu [m] | gps_imu [m] | gps_vo_imu [m] | gps_vo_imu / better single |")
    print("|---|---|---|---|---|---|")
    for label, flights_ in rows.items():
        for f in flights_:
            a = f["ate"]
            print(f"| {label} | {f['seed']} | {a['vo_imu']:.2f} | {a['gps_imu']:.2f} | {a['gps_vo_imu']:.2f} | "
                  f"{f['ratio']:.2f} |")
    print("\n| scenario | n | " + " | ".join(f"{m} [m]" for m in METHODS) + " | ratio (target ≤ 0.7) |")
    print("|---|---|" + "---|" * (len(METHODS) + 1))
    for label, flights_ in rows.items():
        seeds = [f["seed"] for f in flights_]
        cols = [_mean_ci(seeds, [f["ate"][m] for f in flights_]) for m in METHODS]
        ratio = _mean_ci(seeds, [f["ratio"] for f in flights_])
        print(f"| {label} | {len(flights_)} | " + " | ".join(cols) + f" | {ratio} |")
    if args.json:
        from skytwin.io.atomic import write_text_atomic

        write_text_atomic(Path(args.json), json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
