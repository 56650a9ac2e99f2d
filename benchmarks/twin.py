"""Benchmark: the digital twin — predictor vs the setpoint baseline, and the paper's fault
experiment with the twin EKF in the loop. Reports seeds ≥ 1000 only (tuning used seeds 0–99).

Run:  .venv/bin/python benchmarks/twin.py [--seeds 1000 1001 1002] [--out DIR] [--predictor-s 120]

Everything runs through `skytwin.flight.stand_in.fly_twin`: the real vehicle (the seed's parameter errors
and wind) flown closed on an estimate, the MuJoCo twin (nominal, still air) fed only what the link
carries. The multi-sensor estimate is the flight driver's **stand-in** (truth + Gauss–Markov + white
error + the scenario's GPS faults, VIO-like fault-free velocity), not the rendered `gps_vo_imu` pipeline.

1. Predictors (`paper` and `aggressive`, first `--predictor-s` seconds, no faults, the vehicle on the
   stand-in): RMS position error against truth of the prediction for each estimate time made from the
   link inputs before it (0.1 s ahead), for two stand-ins: "VIO-grade" (5 cm white) and "GPS-grade"
   (0.6 m Gauss–Markov, τ 30 s, + 0.1 m white).
2. Fault experiment (`paper`, 400 s: east ramp 0.05 m/s over 50–150 s, 10 m east step over 250–350 s):
   the flight closed on the twin EKF (`gps_vo_imu_twin`); on the same data the stand-in itself (the
   naive multi-sensor estimate, which passes the faults through) and the same EKF without the twin.
   Also the trap: the same closed loop without the estimate's velocity.
Writes `twin.json` and `fig16_seed<N>.png` (x error over time, fault windows shaded) to `--out`.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from skytwin.core.scenario import load_scenario
from skytwin.flight.stand_in import TwinFlightOptions, fault_window_errors, fly_twin

STAND_INS = {"vio_grade": {"white_sigma_m": 0.05, "bias_sigma_m": 0.0},
             "gps_grade": {"white_sigma_m": 0.1, "bias_sigma_m": 0.6}}


def predictor_rows(seeds: list[int], duration_s: float) -> list[dict]:
    rows = []
    for scenario in ("paper", "aggressive"):
        for grade, noise in STAND_INS.items():
            for seed in seeds:
                t0 = time.perf_counter()
                r = fly_twin(scenario, TwinFlightOptions(seed=seed, duration_s=duration_s, faults=False, **noise))
                rows.append({"scenario": scenario, "stand_in": grade, "seed": seed,
                             "wall_s": round(time.perf_counter() - t0, 1),
                             **{f"{k}_truth_rmse_m": v["truth_rmse_m"] for k, v in r.scores.items()},
                             "twin_estimate_rmse_m": r.scores["twin"]["estimate_rmse_m"],
                             "setpoint_estimate_rmse_m": r.scores["setpoint"]["estimate_rmse_m"]})
                print(json.dumps(rows[-1]), flush=True)
    return rows


def fig16(path: Path, r, scenario, seed: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for i, (ax, axis) in enumerate(zip(axes, "xyz", strict=True)):
        ax.plot(r.t, r.estimate[:, i] - r.truth[:, i], lw=0.8, color="tab:red", label="multi-sensor (naive stand-in)")
        ax.plot(r.t, r.ekf[:, i] - r.truth[:, i], lw=0.9, color="tab:blue", label="with the twin (gps_vo_imu_twin)")
        for f in scenario.gps.faults:
            ax.axvspan(f.t_start_s, f.t_end_s, color="0.85", zorder=0)
        ax.set_ylabel(f"{axis} error [m]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=8)
    axes[0].set_title(f"paper, seed {seed}: position error, closed loop on the twin EKF (fault windows shaded)")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fault_rows(seeds: list[int], out: Path) -> list[dict]:
    scenario = load_scenario("paper")
    noise = STAND_INS["gps_grade"]
    rows = []
    for seed in seeds:
        sc = scenario.with_overrides(seed=seed)
        for variant, extra in (("closed_loop", {}), ("trap_no_velocity", {"estimate_velocity": False})):
            t0 = time.perf_counter()
            r = fly_twin(sc, TwinFlightOptions(control="twin_ekf", **noise, **extra))
            row = {"seed": seed, "variant": variant, "wall_s": round(time.perf_counter() - t0, 1),
                   "naive_stand_in": fault_window_errors(r, sc, r.estimate),
                   "gps_vo_imu_twin": fault_window_errors(r, sc, r.ekf),
                   "ekf_no_twin": fault_window_errors(r, sc, r.ekf_no_twin),
                   "statuses": {s: r.ekf_status.count(s) for s in sorted(set(r.ekf_status))},
                   "twin_resyncs": r.twin_stats.get("resyncs"), "wind_mean_m_s": r.wind_mean_m_s}
            rows.append(row)
            print(json.dumps(row), flush=True)
            if variant == "closed_loop":
                fig16(out / f"fig16_seed{seed}.png", r, sc, seed)
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1000, 1001, 1002])
    ap.add_argument("--out", type=Path, default=Path("/tmp/skytwin-bench-twin"))
    ap.add_argument("--predictor-s", type=float, default=120.0)
    ap.add_argument("--skip-faults", action="store_true")
    args = ap.parse_args()
    if min(args.seeds) < 1000:
        ap.error("report seeds must be ≥ 1000 (0–99 are for tuning)")
    args.out.mkdir(parents=True, exist_ok=True)
    result = {"seeds": args.seeds, "predictors": predictor_rows(args.seeds, args.predictor_s)}
    if not args.skip_faults:
        result["faults"] = fault_rows(args.seeds, args.out)
    (args.out / "twin.json").write_text(json.dumps(result, indent=1))
    print(f"wrote {args.out / 'twin.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
