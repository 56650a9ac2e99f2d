"""The wind filter again, offline, over flights' recorded streams, with its options as flown or changed.

For each `skytwin run` folder (a study's cells: STUDY/cells/*/seed_*/run) the twin EKF is replayed from
`trajectories/gps_vo_imu_twin.inputs.npz` with the flight's own options (which reproduces its output exactly),
and the wind filter (`skytwin.fusion.wind`) runs over the dataset's `imu0` and those outputs as in the
flight: the specific force averaged between EKF outputs, the EKF's velocity, its velocity covariance and
attitude, airborne as the loop decides it (`skytwin.flight.landing`: the EKF's height, and no touch-down seen
from the setpoints the loop was given, which setpoint0 holds). The rows: `as flown` (the flight's
own `metrics.json` figure, from the filter of the flight's commit), `default` (today's `WindFilterOptions`),
and one per `--variant NAME:FIELD=VALUE,...` (e.g. `free_vertical:vertical_wind=estimated`).

Scored as `metrics.json` scores the wind (horizontal RMSE of 10-s window means after 30 s, the windows flown
throughout), plus the RMS of the EKF's horizontal velocity error over the same windows (the filter takes that error one
to one) and the reported-σ consistency (mean NEES of the window errors, 2 dof, against the mean reported covariance).

    .venv/bin/python benchmarks/wind_replay.py RUN_OR_STUDY [--variant NAME:FIELD=VALUE,...]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from skytwin.core.measurements import ImuSample, PoseEstimate
from skytwin.core.twin_ekf_options import TwinEkfOptions
from skytwin.eval.wind import window_edges, window_means
from skytwin.flight.closed_loop import takeoff_height_m
from skytwin.flight.landing import TouchdownDetector
from skytwin.flight.run import WIND_SCORED_ABOVE_PAD_M, wind_truth_score
from skytwin.fusion.twin_ekf import TwinEkf, TwinStep
from skytwin.fusion.wind import WindFilter, WindFilterOptions
from skytwin.io.ekf_inputs import read_ekf_inputs
from skytwin.io.euroc import EurocReader
from skytwin.io.truth import TruthReader
from skytwin.twin_link.vehicle import merge_streams
from skytwin.vehicle.params import load_nominal_params


def ekf_outputs(run: Path) -> tuple[list, list]:
    """The twin EKF replayed with the flight's options: its outputs and velocity covariances (3×3)."""
    steps, recorded = read_ekf_inputs(run / "trajectories" / "gps_vo_imu_twin.inputs.npz")
    ekf = TwinEkf(TwinEkfOptions.model_validate(recorded))
    outputs, velocity_cov = [], []
    for z, twin, t, velocity_body, baro in steps:
        outputs.append(ekf.step(z, TwinStep(*twin) if twin is not None else None, t=t, velocity_body=velocity_body,
                                baro=baro))
        velocity_cov.append(ekf.P[3:6, 3:6].copy())
    return outputs, velocity_cov


def wind_replay(run: Path, imu: list[ImuSample], outputs: list, velocity_cov: list, options: WindFilterOptions):
    """The wind filter over the flight's IMU and EKF outputs: (t, wind ENU, reported covariance) arrays."""
    nominal = load_nominal_params()
    reader = EurocReader(run / "dataset")
    noise = reader.sensor_yaml("imu0")["accelerometer_noise_density"]
    wind = WindFilter(nominal.drag_factor_kg_m / nominal.body.mass_kg, float(noise), options)
    touchdown = TouchdownDetector(takeoff_height_m())
    setpoints = reader.setpoints()  # those the loop was given; at each output, the latest at or before it
    setpoint_t = np.array([sp.t for sp in setpoints])
    marks = [PoseEstimate(o.t, np.zeros(3), np.array([1.0, 0, 0, 0])) for o in outputs]
    estimates, k = [], 0
    for item in merge_streams(imu, marks):
        if isinstance(item, ImuSample):
            wind.add_imu(item)
            continue
        out = outputs[k]
        i = int(np.searchsorted(setpoint_t, out.t + 1e-9, side="right")) - 1
        airborne = touchdown.airborne(setpoints[i] if i >= 0 else None, float(out.position_world[2]),
                                      float(out.velocity_world[2]))
        estimates.append(wind.step(out.t, out.velocity_world, velocity_cov[k], out.quat_wxyz, airborne))
        k += 1
    return (np.array([e.t for e in estimates]), np.array([e.wind_world for e in estimates]),
            np.array([e.covariance for e in estimates]))


def scores(run: Path, outputs, t, w, cov) -> dict:
    truth = TruthReader(run / "dataset")
    wind_true, state = truth.wind(), truth.groundtruth()
    out = wind_truth_score(t, w, run / "dataset")
    edges = window_edges(min(float(t[-1]), float(wind_true.t[-1])))
    error = window_means(t, w[:, :2], edges) - window_means(wind_true.t, wind_true.wind_world[:, :2], edges)
    grounded = state.position_world[:, 2] - state.position_world[0, 2] < WIND_SCORED_ABOVE_PAD_M
    flown = window_means(state.t, grounded.astype(float)[:, None], edges)[:, 0] == 0.0
    ekf_v = np.array([o.velocity_world[:2] for o in outputs])
    true_v = np.column_stack([np.interp(t, state.t, state.velocity_world[:, i]) for i in range(2)])
    v_error = window_means(t, ekf_v - true_v, edges)
    ok = np.isfinite(error).all(axis=1) & flown
    nees = [float(error[i] @ np.linalg.solve(cov[(t >= edges[i]) & (t < edges[i + 1])][:, :2, :2].mean(axis=0),
                                             error[i])) for i in np.nonzero(ok)[0]]
    out["velocity_rms_h_m_s"] = float(np.sqrt(np.mean(np.sum(v_error[ok] ** 2, axis=1))))
    out["nees_h"] = float(np.mean(nees)) if nees else float("nan")
    return out


def parse_variant(text: str) -> tuple[str, dict]:
    """`NAME:FIELD=VALUE,...` → (name, {field: value}), checked against WindFilterOptions."""
    from skytwin.core.config import parse_overrides

    name, _, body = text.partition(":")
    fields = parse_overrides([item for item in body.split(",") if item])
    WindFilterOptions.model_validate(fields)
    return name, fields


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("path", type=Path, help="a `skytwin run` folder or a `skytwin study` folder")
    parser.add_argument("--variant", action="append", default=[], metavar="NAME:FIELD=VALUE,...",
                        help="a row with these WindFilterOptions (repeatable)")
    parser.add_argument("--scenario", help="only the cells of this scenario")
    args = parser.parse_args()
    variants = [("default", {})] + [parse_variant(v) for v in args.variant]
    pattern = f"cells/{args.scenario or '*'}/seed_*/run"
    runs = [args.path] if (args.path / "trajectories").is_dir() else sorted(args.path.glob(pattern))
    runs = [r for r in runs if (r / "trajectories" / "gps_vo_imu_twin.inputs.npz").is_file()
            and (r / "dataset" / "truth" / "wind.csv").is_file()]
    if not runs:
        print(f"{args.path}: no run with a twin EKF inputs file and truth/wind.csv", file=sys.stderr)
        return 2
    print("| flight | filter | wind RMSE h [m/s] | EKF velocity RMS h [m/s] | NEES h (2 dof) |")
    print("|---|---|---|---|---|")
    totals: dict[str, list] = {"as flown": [], **{name: [] for name, _ in variants}}
    for run in runs:
        name = "/".join(run.parts[-3:-1]) if run.name == "run" else run.name
        flown = json.loads((run / "metrics.json").read_text()).get("wind", {}).get("rmse_h_10s_m_s")
        totals["as flown"].append(flown)
        print(f"| {name} | as flown | {flown:.3f} | | |")
        imu = EurocReader(run / "dataset").imu()
        outputs, velocity_cov = ekf_outputs(run)
        for label, fields in variants:
            m = scores(run, outputs, *wind_replay(run, imu, outputs, velocity_cov,
                                                  WindFilterOptions.model_validate(fields)))
            totals[label].append(m["rmse_h_10s_m_s"])
            print(f"| {name} | {label} | {m['rmse_h_10s_m_s']:.3f} | {m['velocity_rms_h_m_s']:.3f} | "
                  f"{m['nees_h']:.2f} |", flush=True)
    for label, values in totals.items():
        print(f"| mean | {label} | {np.mean(values):.3f} | | |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
