"""A whole study with `--dataset none` against `--dataset png`, side by side in one run (default: `paper-quick`).

Each mode runs the shipped spec unchanged but for its `dataset` option (a copy of the spec written into OUT),
as `skytwin study SPEC --out OUT/MODE` in a subprocess, one after the other on the same machine. For each: the
command's wall time, the summed per-cell wall time, the disk the study folder takes, and the load average
before and after (any other load skews the times). Then whether the two give the same `aggregates` and
`paired` in study.json (they should: the images are written, not read, by the estimators).

    .venv/bin/python benchmarks/study_modes.py [--spec paper-quick] [--modes none,png] [--out DIR]

`png` on `paper-quick` writes about 36 GB; OUT must have the room.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import yaml

from skytwin.study.spec import resolve_study_path


def folder_bytes(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


def one(spec_path: Path, mode: str, out: Path) -> dict:
    spec = yaml.safe_load(spec_path.read_text(encoding="utf-8"))
    spec["name"] = f"{spec['name']}-{mode}"
    spec.setdefault("options", {})["dataset"] = mode
    spec_copy = out / f"{spec['name']}.yaml"
    spec_copy.write_text(yaml.safe_dump(spec, sort_keys=False), encoding="utf-8")
    folder = out / mode
    load_before = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "skytwin.app.cli", "study", str(spec_copy), "--out", str(folder),
                           "--no-progress"], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"skytwin study ({mode}) failed with exit {proc.returncode}: "
                         f"{proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else ''}")
    document = json.loads((folder / "study.json").read_text(encoding="utf-8"))
    cells = document["cells"]
    return {"mode": mode, "wall_s": round(wall, 1), "cells": len(cells),
            "finished": sum(c["status"] == "finished" for c in cells),
            "cell_wall_s": round(sum(c["wall_s"] or 0.0 for c in cells), 1),
            "disk_gb": round(folder_bytes(folder) / 1e9, 2), "load_before": round(load_before, 2),
            "load_after": round(os.getloadavg()[0], 2), "aggregates": document["aggregates"],
            "paired": document["paired"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--spec", default="paper-quick", help="a shipped spec name or a YAML path")
    parser.add_argument("--modes", default="none,png", help="the datasets to compare, in order")
    parser.add_argument("--out", type=Path, default=Path("out/bench_study_modes"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    spec_path = resolve_study_path(args.spec)
    print(f"machine: {os.cpu_count()} cores; spec {spec_path}", flush=True)
    rows = []
    for mode in args.modes.split(","):
        row = one(spec_path, mode, args.out)
        rows.append(row)
        print(f"--dataset {mode:<4}: {row['finished']}/{row['cells']} cells, study wall {row['wall_s'] / 60:.1f} min "
              f"(cells {row['cell_wall_s']:.0f} s in all), {row['disk_gb']:.2f} GB, load average "
              f"{row['load_before']:.1f} → {row['load_after']:.1f}", flush=True)
    same = all(r["aggregates"] == rows[0]["aggregates"] and r["paired"] == rows[0]["paired"] for r in rows[1:])
    print(f"same aggregates and paired comparisons: {same}")
    summary = [{k: v for k, v in r.items() if k not in ("aggregates", "paired")} for r in rows]
    (args.out / "study_modes.json").write_text(json.dumps({"cores": os.cpu_count(), "rows": summary, "same": same},
                                                          indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
