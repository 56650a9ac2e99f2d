"""Estimator mismatch: the fusers with their defaults beside the same fusers given the generator's true model.

Reads a finished `skytwin study mismatch` folder (the generator's GPS and IMU errors varied per label, the
estimators on their defaults). Each cell's recorded flight (its dataset's imu0/gps0 and the VIO track the
loop ran online, `trajectories/vo_imu.txt`, back to the VIO's own marginals, with the depth camera's ground ranges
the flight recorded) is fused again offline, twice:
- **defaults**: what every user gets. `gps_imu` estimates the bias share from the log (τ 120 s);
  `gps_vo_imu` measures it online on the fixes' changes against the VIO (`fusion.gps_error_split`), from a
  generic receiver's split until it can (`GENERIC_GPS_BIAS_SHARE`; τ `GENERIC_GPS_BIAS_TAU_S` for both);
- **matched**: both told the generator's own model, read from the cell's scenario: the slow share
  1 − `gps.white_fraction`, τ `gps.bias_tau_s`, the eph/epv scale 1 / `gps.reported_sigma_scale`, and, for
  `gps_imu`, the IMU noise densities' ratio to the datasheet's. The VIO ran online on the datasheet's IMU
  noise and is not re-run, so `gps_vo_imu` gets no IMU correction.
Both are scored against the dataset's truth (`skytwin.eval.evaluate`: ATE in ENU, mean position NEES of 3
dof). Per label: mean and Student-t 95 % CI over the seeds, and the per-seed ratio of the defaults' ATE to
the matched run's. The targets: mean NEES within [0.5, 3]× 3 dof, ATE ratio ≤ 1.25. Each cell's line also gives
the flight's own figures (`as flown`, its metrics.json): the offline graph does not replay the loop's magnetometer
heading or its keyframes as they came, so its defaults are close to the flight's, not equal.

    .venv/bin/python benchmarks/mismatch.py STUDY_DIR [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

METHODS = ("gps_imu", "gps_vo_imu")
NEES_DOF = 3


def matched_options(scenario) -> tuple[dict, dict]:
    """(GpsImuOptions, PoseGraphOptions) updates that tell the fusers the generator's true model."""
    from skytwin.core.scenario import ImuConfig

    gps = scenario.gps
    common = {"gps_bias_fraction": 1.0 - gps.white_fraction, "gps_bias_tau_s": gps.bias_tau_s,
              "gps_sigma_scale": 1.0 / gps.reported_sigma_scale}
    stock = ImuConfig()
    # the true densities over the stock ones: the factor the datasheet (what sensor.yaml says) is off by
    ratio = max(scenario.imu.gyro_noise_density / stock.gyro_noise_density,
                scenario.imu.accel_noise_density / stock.accel_noise_density)
    fixed = {**common, "gps_error_model": "fixed"}  # the told share, not one measured on the log
    return {**fixed, "imu_noise_scale": 2.0 * ratio}, fixed


def fuse_cell(cell: Path, matched: bool, work: Path) -> dict[str, dict]:
    """{method: metrics} of gps_imu and gps_vo_imu re-fused offline on one finished cell."""
    from skytwin.core.scenario import load_scenario
    from skytwin.eval.evaluate import evaluate
    from skytwin.flight.closed_loop import takeoff_height_m
    from skytwin.fusion import run as fusion_run
    from skytwin.fusion.options import GpsImuOptions, PoseGraphOptions
    from skytwin.fusion.vio_track import VioTrack
    from skytwin.io.ekf_inputs import recorded_ground_ranges
    from skytwin.io.trajectory import write_tum_estimates

    run, scenario = cell / "run", load_scenario(cell / "scenario.yaml")  # the cell's plan, as it flew
    dataset = run / "dataset"
    gps_imu_update, graph_update = matched_options(scenario) if matched else ({}, {})
    # the graph's input in flight: the VIO's own marginals (vo_imu.txt carries its calibration drift on top) and
    # the depth camera's ground ranges
    vio = fusion_run.without_calibration_drift(VioTrack.read(run / "trajectories" / "vo_imu.txt"))
    ranges = recorded_ground_ranges(run / "trajectories" / "gps_vo_imu_twin.inputs.npz")
    results = {
        "gps_imu": fusion_run.fuse_gps_imu(dataset, GpsImuOptions(**gps_imu_update)),
        "gps_vo_imu": fusion_run.fuse_pose_graph(dataset, vio, options=PoseGraphOptions(
            takeoff_height_m=takeoff_height_m(), **graph_update), ranges=ranges),
    }
    paths = []
    for name, result in results.items():
        path = work / f"{name}.txt"
        write_tum_estimates(path, result.causal)
        paths.append(path)
    document, _ = evaluate(dataset, paths)
    return document["methods"]


def summary(values: list[float]) -> str:
    from skytwin.study.stats import summarize

    s = summarize(list(range(len(values))), values)
    lo, hi = s["ci95"]
    if s["n"] < 2 or not np.isfinite(lo):
        return f"{s['mean']:.2f}"
    return f"{s['mean']:.2f} [{lo:.2f}, {hi:.2f}]"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("study", help="a finished `skytwin study mismatch` folder")
    parser.add_argument("--json", help="also write the per-cell figures here")
    args = parser.parse_args()
    cells_root = Path(args.study) / "cells"
    if not cells_root.is_dir():
        print(f"mismatch: {cells_root}: no such folder (run `skytwin study mismatch --out {args.study}` first)",
              file=sys.stderr)
        return 2
    print(f"machine: {os.cpu_count()} cores, load average before {os.getloadavg()[0]:.2f}", flush=True)
    rows: dict[str, list[dict]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label_dir in sorted(p for p in cells_root.iterdir() if p.is_dir()):
            for cell in sorted(label_dir.glob("seed_*")):
                if not (cell / "run" / "metrics.json").exists():
                    continue
                row = {"seed": int(cell.name.split("_")[1])}
                for matched in (False, True):
                    work = Path(tmp) / f"{label_dir.name}_{cell.name}_{int(matched)}"
                    work.mkdir()
                    row["matched" if matched else "defaults"] = fuse_cell(cell, matched, work)
                rows.setdefault(label_dir.name, []).append(row)
                flown = json.loads((cell / "run" / "metrics.json").read_text())["methods"]
                print(f"  {label_dir.name} {cell.name}: " + ", ".join(
                    f"{m} ATE {row['defaults'][m]['ate_m']:.2f}/{row['matched'][m]['ate_m']:.2f} m "
                    f"(as flown {flown[m]['ate_m']:.2f} m, NEES {flown[m]['nees_mean']:.1f})"
                    for m in METHODS), flush=True)
    print("\n| generator | method | ATE defaults [m] | ATE matched [m] | ATE ratio | NEES defaults | NEES matched "
          "| NEES outside the faults, defaults | matched | n |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for label, cell_rows in rows.items():
        for m in METHODS:
            ate_d = [r["defaults"][m]["ate_m"] for r in cell_rows]
            ate_m = [r["matched"][m]["ate_m"] for r in cell_rows]
            nees_d = [r["defaults"][m]["nees_mean"] / NEES_DOF for r in cell_rows]
            nees_m = [r["matched"][m]["nees_mean"] / NEES_DOF for r in cell_rows]
            outside_d = [r["defaults"][m]["nees_outside_faults_mean"] / NEES_DOF for r in cell_rows]
            outside_m = [r["matched"][m]["nees_outside_faults_mean"] / NEES_DOF for r in cell_rows]
            ratio = [d / x for d, x in zip(ate_d, ate_m, strict=True)]
            print(f"| {label} | {m} | {summary(ate_d)} | {summary(ate_m)} | {summary(ratio)} | "
                  f"{summary(nees_d)}× | {summary(nees_m)}× | {summary(outside_d)}× | {summary(outside_m)}× | "
                  f"{len(cell_rows)} |")
    print("\nNEES is given per dof (÷ 3): the target is [0.5, 3]×; the ATE ratio target ≤ 1.25. Outside the faults: "
          "the mean over the poses outside the GPS fault windows (a fault taken in is inconsistent by design).")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
