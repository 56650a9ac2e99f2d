"""Benchmark: GPS fusion on rendered datasets, reporting seeds (≥ 1000) only.

Run:  .venv/bin/python benchmarks/fusion.py [--seeds 1000 1001] [--work DIR] [--keep] [--reuse]

For each seed it generates three 125-s scenarios with the camera (`skytwin generate`), runs the VIO
once (`skytwin vio`), then `skytwin fuse` in every mode on that VIO output and `skytwin eval`:
- `default` (shipped): laps + figure-eight, east ramp 0.15 m/s over 15–45 s, east 10 m step over 75–105 s;
- `ramp005`: the same flight with the paper's 0.05 m/s east ramp over 20–100 s (4 m at its end);
- `outage30`: the same flight with one 30-s GPS outage over 40–70 s.
Targets: ATE(gps_vo_imu) ≤ 0.7·min(ATE(vo_imu), ATE(gps_imu)) on default; the step keeps the
gps_vo_imu error ≤ 1.5 m, the 0.05 m/s ramp ≤ 2 m (naive for contrast); the outage's error growth
≤ 1 % of the distance flown in it; mean NEES in [0.5, 2]·3.

Because the GPS error is mostly a slow bias of metres (u-blox M8 class: 2.5 m CEP; its mean over a run
is not observable by any estimator without an absolute reference), the fault rows report two numbers:
the absolute error in the window (`max`) and the *fault-induced* error: the largest deviation of the
error vector inside the window from its mean over the 10 s before the window (`induced`).
Outage growth = max ‖e(t) − e(t_start)‖ inside the outage / truth path length over the outage.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from skytwin.core.methods import FUSE_MODES
from skytwin.eval.evaluate import score_trajectory
from skytwin.io.truth import TruthReader

MODES = FUSE_MODES
BASE = {"description": "benchmark variant of default", "duration_s": 125.0,
        "trajectory": {"kind": "laps_figure8", "altitude_m": [3.0, 8.0], "speed_m_s": 3.5, "laps": 1}}
SCENARIOS = {
    "default": None,
    "ramp005": {**BASE, "name": "ramp005", "gps": {"faults": [
        {"kind": "ramp", "axis": "east", "t_start_s": 20.0, "t_end_s": 100.0, "magnitude": 0.05}]}},
    "outage30": {**BASE, "name": "outage30", "gps": {"outages": [{"t_start_s": 40.0, "t_end_s": 70.0}]}},
}


def _run(*args: str) -> float:
    t0 = time.perf_counter()
    result = subprocess.run([sys.executable, "-m", "skytwin.app.cli", *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"skytwin {' '.join(args)} failed:\n{result.stderr[-3000:]}")
    return time.perf_counter() - t0


def _window_stats(t, err, start, end):
    inside = (t >= start) & (t < end)
    pre = (t >= start - 10.0) & (t < start)
    base = err[pre].mean(axis=0) if pre.any() else np.zeros(3)
    return {"max": float(np.linalg.norm(err[inside], axis=1).max()),
            "induced": float(np.linalg.norm(err[inside] - base, axis=1).max())}


def _outage_growth(t, err, truth, start, end):
    inside = (t >= start) & (t < end)
    first = np.flatnonzero(inside)[0]
    growth = float(np.linalg.norm(err[inside] - err[first], axis=1).max())
    k = (truth.t >= start) & (truth.t < end)
    dist = float(np.sum(np.linalg.norm(np.diff(truth.position_world[k], axis=0), axis=1)))
    return {"growth_m": growth, "distance_m": dist, "growth_pct": 100.0 * growth / dist}


def run_case(work: Path, scenario: str, seed: int, reuse: bool = False) -> dict:
    ds = work / f"{scenario}_{seed}"
    spec = SCENARIOS[scenario]
    source = scenario
    if spec is not None:
        source = str(work / f"{scenario}.yaml")
        Path(source).write_text(yaml.safe_dump(spec))
    out = work / f"out_{scenario}_{seed}"
    timing = {}
    if not (reuse and (ds / "mav0").is_dir() and (out / "vio.txt").is_file()):
        timing["generate_s"] = _run("generate", "--scenario", source, "--seed", str(seed), "--out", str(ds),
                                    "--force", "--no-progress")
        out.mkdir(exist_ok=True)
        timing["vio_s"] = _run("vio", str(ds), "--out", str(out / "vio.txt"), "--no-progress", "--force")
    failed = {}
    for mode in MODES:
        extra = [] if mode == "gps_imu" else ["--vio", str(out / "vio.txt")]
        try:
            timing[f"{mode}_s"] = _run("fuse", str(ds), "--mode", mode, "--out", str(out / f"{mode}.txt"), *extra,
                                       "--force")
        except SystemExit as error:  # a failed mode is a result too: report it, go on
            failed[mode] = str(error).splitlines()[-1]
    modes = [m for m in MODES if m not in failed]
    _run("eval", str(ds), *(str(out / f"{m}.txt") for m in modes), "--out", str(out / "metrics.json"), "--force",
         "--plot", str(out / "plots"))
    metrics = json.loads((out / "metrics.json").read_text())["methods"]
    truth_reader = TruthReader(ds)
    truth = truth_reader.groundtruth()
    windows = [(f.t_start_s, f.t_end_s) for f in truth_reader.faults()]
    case = {"scenario": scenario, "seed": seed, "metrics": metrics, "timing": timing, "faults": {}, "outage": {},
            "failed": failed}
    for mode in modes:
        r = score_trajectory(out / f"{mode}.txt", truth, windows)
        case["faults"][mode] = [_window_stats(r.t, r.error, a, b) for a, b in windows]
        if scenario == "outage30":
            case["outage"][mode] = _outage_growth(r.t, r.error, truth, 40.0, 70.0)
    fixes = (out / "gps_vo_imu.fixes.csv").read_text().splitlines()[1:]
    decisions: dict[str, int] = {}
    for line in fixes:
        decisions[line.split(",")[1]] = decisions.get(line.split(",")[1], 0) + 1
    case["fix_decisions"] = decisions
    return case


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1000])
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    parser.add_argument("--work", type=Path, help="work folder (default: a temporary one)")
    parser.add_argument("--keep", action="store_true", help="keep the datasets")
    parser.add_argument("--json", type=Path, help="also write all results here")
    parser.add_argument("--reuse", action="store_true", help="reuse datasets and VIO outputs already in --work")
    args = parser.parse_args()
    if any(s < 1000 for s in args.seeds):
        raise SystemExit("report on seeds ≥ 1000 only (0–99 are for tuning)")
    work = args.work or Path(tempfile.mkdtemp(prefix="skytwin-fusion-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    cases = []
    for seed in args.seeds:
        for scenario in args.scenarios:
            print(f"… {scenario} seed {seed}", flush=True)
            cases.append(run_case(work, scenario, seed, args.reuse))
            c = cases[-1]
            print(json.dumps({k: c[k] for k in ("scenario", "seed", "faults", "outage", "fix_decisions", "failed")}),
                  flush=True)
            for mode, m in c["metrics"].items():
                print(f"   {mode:17s} ATE {m['ate_m']:.3f}  aligned {m['ate_aligned_m']:.3f}  RPE1 {m['rpe_1m']}  "
                      f"RPE10 {m['rpe_10m']}  NEES {m['nees_mean']}  faults {m['fault_windows']}  "
                      f"outside {m['outside_faults_rmse_m']}", flush=True)
            print(f"   timing {c['timing']}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(cases, indent=2))
    if not args.keep and args.work is None:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
