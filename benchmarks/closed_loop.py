"""The paper's fault experiment on the real pipeline: `skytwin run` per seed, every estimator online in the loop.

For each seed: one closed-loop flight (controller on gps_vo_imu_twin), then the twin targets' ratios from its
metrics.json, all on the same sensor streams:
- twin / naive and twin / gps_vo_imu: maximum position error inside the fault windows;
- twin outside the windows vs gps_vo_imu (RMSE, the "+5 %" target);
- the twin predictor vs "the vehicle is at its setpoint" (RMS against truth, t ≥ 5 s).

    .venv/bin/python benchmarks/closed_loop.py --scenario paper --seeds 1000 1001 --out out/bench_loop

Writes OUT/seed<N>/ (a full `skytwin run` output each, ~6 GB for 400 s) and OUT/closed_loop.json.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path


def ratios(metrics: dict) -> dict:
    m = metrics["methods"]
    twin, naive, robust = m["gps_vo_imu_twin"], m["gps_vo_imu_naive"], m["gps_vo_imu"]
    pred = metrics["scenario"]["flight"]["predictor_rmse_m"]
    return {
        "twin_max_m": twin["fault_windows"]["max_m"], "naive_max_m": naive["fault_windows"]["max_m"],
        "robust_max_m": robust["fault_windows"]["max_m"],
        "twin_over_naive": twin["fault_windows"]["max_m"] / naive["fault_windows"]["max_m"],
        "twin_over_robust": twin["fault_windows"]["max_m"] / robust["fault_windows"]["max_m"],
        "twin_outside_m": twin["outside_faults_rmse_m"], "robust_outside_m": robust["outside_faults_rmse_m"],
        "outside_ratio": twin["outside_faults_rmse_m"] / robust["outside_faults_rmse_m"],
        "ate_m": {k: v["ate_m"] for k, v in m.items()},
        "predictor_twin_m": pred["twin"], "predictor_setpoint_m": pred["setpoint"],
        "setpoint_over_twin": pred["setpoint"] / pred["twin"],
    }


def per_window(run_dir: Path) -> dict:
    """Max position error [m] of each method inside each fault window separately (ramp, step), from the run's
    trajectories and the dataset's truth (nearest truth sample, 100 Hz)."""
    import numpy as np

    from skytwin.io.trajectory import read_tum
    from skytwin.io.truth import TruthReader

    truth = read_tum(run_dir / "trajectories" / "groundtruth.txt")
    faults = TruthReader(run_dir / "dataset").faults()
    out = {}
    for name in ("gps_vo_imu", "gps_vo_imu_naive", "gps_vo_imu_twin"):
        est = read_tum(run_dir / "trajectories" / f"{name}.txt")
        i = np.clip(np.searchsorted(truth.t, est.t), 0, len(truth.t) - 1)
        err = np.linalg.norm(est.position_world - truth.position_world[i], axis=1)
        out[name] = {f.kind: round(float(err[(est.t >= f.t_start_s) & (est.t <= f.t_end_s)].max()), 3)
                     for f in faults}
    return out


def main() -> None:
    from skytwin.core.errors import SkytwinError
    from skytwin.flight.run import RunOptions, run

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1000])
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--measurement", default="gps_vo_imu_naive")
    parser.add_argument("--out", default="out/bench_loop")
    args = parser.parse_args()
    out = Path(args.out)
    rows = {}
    for seed in args.seeds:
        t0 = time.perf_counter()
        try:
            result = run(RunOptions(scenario=args.scenario, out=out / f"seed{seed}", duration_s=args.duration,
                                    seed=seed, progress=False, measurement=args.measurement))
        except SkytwinError as error:  # say so and go on with the next seed
            rows[seed] = {"failed": str(error)[:500], "wall_s": round(time.perf_counter() - t0, 1)}
            print(f"seed {seed}: FAILED ({str(error)[:200]})", flush=True)
            continue
        rows[seed] = {**ratios(result.metrics), "per_window_max_m": per_window(out / f"seed{seed}"),
                      "wall_s": round(time.perf_counter() - t0, 1)}
        r = rows[seed]
        print(f"seed {seed}: in windows twin {r['twin_max_m']:.2f} m, naive {r['naive_max_m']:.2f} m "
              f"({r['twin_over_naive']:.2f}×), gps_vo_imu {r['robust_max_m']:.2f} m ({r['twin_over_robust']:.2f}×); "
              f"outside twin {r['twin_outside_m']:.2f} vs {r['robust_outside_m']:.2f} m ({r['outside_ratio']:.2f}×); "
              f"predictor twin {r['predictor_twin_m']:.2f} vs setpoint {r['predictor_setpoint_m']:.2f} m; "
              f"wall {r['wall_s']:.0f} s; per window {r['per_window_max_m']}", flush=True)
    summary = {"scenario": args.scenario, "measurement": args.measurement, "cores": os.cpu_count(), "seeds": rows}
    (out / "closed_loop.json").write_text(json.dumps(summary, indent=2) + "\n")


if __name__ == "__main__":
    main()
