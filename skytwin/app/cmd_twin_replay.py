"""`skytwin twin replay`: a run's twin EKF again, on the inputs it recorded, with the same or other options."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

NAME = "gps_vo_imu_twin"
#: (label, metrics path under methods.gps_vo_imu_twin) of the side-by-side table
ROWS = (("ATE [m]", ("ate_m",)), ("RMSE outside the fault windows [m]", ("outside_faults_rmse_m",)),
        ("max in the fault windows [m]", ("fault_windows", "max_m")), ("NEES (3 dof)", ("nees_mean",)),
        ("drift alarms", ("lifecycle", "alarms")), ("longest hold [s]", ("lifecycle", "hold_s_max")),
        ("fixes used again after each window [s]", ("lifecycle", "accepted_after_s")))


def add_subparser(sub) -> argparse.ArgumentParser:
    r = sub.add_parser("replay", help="the twin EKF again on a run's recorded inputs", description=__doc__ + (
        " Reads RUN/trajectories/gps_vo_imu_twin.inputs.npz (every step's measurement, twin increment, body "
        "velocity and barometer samples, and the filter's options), replays them through a new TwinEkf with any "
        "--set overrides, writes OUT/gps_vo_imu_twin.txt (+ .cov.csv, .decisions.csv) and OUT/metrics.json "
        "(scored against RUN/dataset's truth), and prints the flight's figures beside the replay's. Unchanged "
        "options reproduce the flight's trajectory exactly; changed ones keep the twin's predictions as flown."))
    r.add_argument("run_dir", metavar="RUN", type=Path, help="a `skytwin run` output folder")
    r.add_argument("--out", required=True, type=Path, help="output folder (created)")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD=VALUE",
                   help="a twin EKF option (skytwin.core.twin_ekf_options.TwinEkfOptions), e.g. jump_sigma=5 or "
                        "baro_bias_sigma_m=1.0; VALUE is YAML (null, true, 0.5); repeatable")
    r.add_argument("--force", action="store_true", help="replace existing output files")
    r.set_defaults(func=run)
    return r


def _value(metrics: dict, path: tuple[str, ...]):
    for key in path:
        if not isinstance(metrics, dict) or key not in metrics:
            return None
        metrics = metrics[key]
    return metrics


def _text(value) -> str:
    if value is None:
        return "—"
    if isinstance(value, list):
        return ", ".join(_text(v) for v in value) or "—"
    return f"{value:.2f}" if isinstance(value, float) else str(value)


def comparison_table(flown: dict, replayed: dict) -> str:
    """Markdown: each figure of the flight's twin EKF beside the replay's."""
    lines = ["| gps_vo_imu_twin | flight | replay |", "|---|---|---|"]
    for label, path in ROWS:
        lines.append(f"| {label} | {_text(_value(flown, path))} | {_text(_value(replayed, path))} |")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from skytwin.core.config import parse_overrides, validate_merged
    from skytwin.core.errors import DatasetError
    from skytwin.core.twin_ekf_options import TwinEkfOptions
    from skytwin.eval.evaluate import evaluate
    from skytwin.fusion.ekf_replay import replay_twin_ekf
    from skytwin.fusion.twin_ekf import records_csv_text
    from skytwin.io.atomic import write_text_atomic
    from skytwin.io.ekf_inputs import read_ekf_inputs
    from skytwin.io.marker import make_output_dir
    from skytwin.io.output_files import claim_output_files, sidecars
    from skytwin.io.trajectory import write_tum_estimates

    recording = args.run_dir / "trajectories" / f"{NAME}.inputs.npz"
    if not recording.is_file():
        raise DatasetError(f"{recording}: no such file (RUN must be a `skytwin run` folder that recorded its twin "
                           "EKF's inputs)")
    overrides = parse_overrides(args.overrides)
    steps, recorded = read_ekf_inputs(recording)
    options = validate_merged(TwinEkfOptions, {**recorded, **overrides}, overrides, str(recording), "--set")
    out = make_output_dir(args.out, "twin-replay")
    trajectory = out / f"{NAME}.txt"
    claim_output_files([*sidecars(trajectory, ".cov.csv", ".decisions.csv"), out / "metrics.json"], args.force)
    outputs, records = replay_twin_ekf(steps, options)
    write_tum_estimates(trajectory, outputs)
    write_text_atomic(trajectory.with_name(f"{NAME}.decisions.csv"), records_csv_text(records))
    metrics, _ = evaluate(args.run_dir / "dataset", [trajectory])
    metrics["replay"] = {"run": str(args.run_dir), "overrides": overrides}
    write_text_atomic(out / "metrics.json", json.dumps(metrics, indent=1) + "\n")
    flown_path = args.run_dir / "metrics.json"
    flown = json.loads(flown_path.read_text()).get("methods", {}).get(NAME, {}) if flown_path.is_file() else {}
    print(comparison_table(flown, metrics["methods"][NAME]))
    print(f"replay: {len(steps)} steps{' with ' + ', '.join(args.overrides) if args.overrides else ''}; "
          f"outputs in {out}")
    return 0
