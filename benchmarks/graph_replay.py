"""The robust pose graph (`gps_vo_imu`) again, offline, over flights' recorded VIO and fixes, with its options changed.

For each `skytwin run` folder (a study's cells: STUDY/cells/*/seed_*/run) the graph runs as `skytwin fuse
--mode gps_vo_imu --vio VIO` does, on the flight's own VIO output (`trajectories/vo_imu.txt`, its covariance taken
back to the VIO's marginals, the graph's input in flight), the dataset's `gps0` and the launch pad's height as in
the flight, once per row: `default` (today's `PoseGraphOptions`) and one per
`--variant NAME:FIELD=VALUE,...`. The flight's own `gps_vo_imu` (online, on the VIO's keyframes, with the
magnetometer's heading) is shown as `as flown`; the offline graph is close to it, not equal. The depth camera's
ground ranges the flight measured (recorded in `trajectories/gps_vo_imu_twin.inputs.npz`) are given to every row;
`--variant noranges:ground_range=false` is the graph without them.

Scored with skytwin's evaluation in ENU (no alignment): ATE, the RMSE outside the fault windows, the mean
NEES (3 dof), the vertical and horizontal RMS, and the paper's ordering, ATE / min(`vo_imu`, `gps_imu`), with
both rivals as flown (`benchmarks/ordering.py`'s figures). Per scenario: the mean and Student-t 95 % CI.

    .venv/bin/python benchmarks/graph_replay.py STUDY [--variant NAME:FIELD=VALUE,...] [--scenario S] [--jobs N]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy import stats

from skytwin.core.measurements import PoseEstimate

KEYS = ("ate_m", "outside_faults_rmse_m", "nees_mean", "rms_z_m", "rms_h_m", "ordering")


def _scores(run: Path, poses: list[PoseEstimate], rivals: dict) -> dict:
    from skytwin.eval.evaluate import evaluate
    from skytwin.io.trajectory import write_tum_estimates
    from skytwin.io.truth import TruthReader

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "gps_vo_imu.txt"
        write_tum_estimates(path, poses)
        m = evaluate(run / "dataset", [path])[0]["methods"]["gps_vo_imu"]
    truth = TruthReader(run / "dataset").groundtruth()
    t = np.array([p.t for p in poses])
    error = np.array([p.position_world for p in poses]) - np.column_stack(
        [np.interp(t, truth.t, truth.position_world[:, i]) for i in range(3)])
    return {"ate_m": m["ate_m"], "outside_faults_rmse_m": m.get("outside_faults_rmse_m"), "nees_mean": m["nees_mean"],
            "rms_z_m": float(np.sqrt(np.mean(error[:, 2] ** 2))),
            "rms_h_m": float(np.sqrt(np.mean(np.sum(error[:, :2] ** 2, axis=1)))),
            "ordering": m["ate_m"] / min(rivals.values())}


def _rivals(run: Path) -> dict:
    """`vo_imu` in ENU (as `benchmarks/ordering.py` scores it) and `gps_imu`, both as flown."""
    from skytwin.eval.evaluate import evaluate

    methods = json.loads((run / "metrics.json").read_text())["methods"]
    vo = evaluate(run / "dataset", [run / "trajectories" / "vo_imu.txt"], frames={"vo_imu": "enu"})[0]
    return {"vo_imu": vo["methods"]["vo_imu"]["ate_m"], "gps_imu": methods["gps_imu"]["ate_m"]}


def one(job: tuple[Path, str, dict, bool]) -> dict:
    """One flight and one row: the offline graph's scores (or the flight's own for `as flown`)."""
    from skytwin.flight.closed_loop import takeoff_height_m
    from skytwin.fusion.options import PoseGraphOptions
    from skytwin.fusion.run import fuse_pose_graph, without_calibration_drift
    from skytwin.fusion.vio_track import VioTrack
    from skytwin.io.ekf_inputs import recorded_ground_ranges
    from skytwin.io.trajectory import read_estimates

    run, label, fields, raw_vio = job
    rivals = _rivals(run)
    if label == "as flown":
        poses = read_estimates(run / "trajectories" / "gps_vo_imu.txt")
    else:
        options = PoseGraphOptions.model_validate({"takeoff_height_m": takeoff_height_m(), **fields})
        vio = VioTrack.read(run / "trajectories" / "vo_imu.txt")
        vio = vio if raw_vio else without_calibration_drift(vio)
        ranges = recorded_ground_ranges(run / "trajectories" / "gps_vo_imu_twin.inputs.npz")
        poses = fuse_pose_graph(run / "dataset", vio, True, options, ranges).causal
    return {"flight": "/".join(run.parts[-3:-1]), "row": label, **_scores(run, poses, rivals)}


def parse_variant(text: str) -> tuple[str, dict]:
    """`NAME:FIELD=VALUE,...` → (name, {field: value}), checked against PoseGraphOptions."""
    from skytwin.core.config import parse_overrides
    from skytwin.fusion.options import PoseGraphOptions

    name, _, body = text.partition(":")
    fields = parse_overrides([item for item in body.split(",") if item])
    PoseGraphOptions.model_validate(fields)
    return name, fields


def _mean_ci(values: list[float]) -> str:
    v = np.array([x for x in values if x is not None], dtype=float)
    if len(v) < 2:
        return f"{v.mean():.2f}" if len(v) else "–"
    half = float(stats.t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / np.sqrt(len(v)))
    return f"{v.mean():.2f} [{v.mean() - half:.2f}, {v.mean() + half:.2f}]"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("path", type=Path, help="a `skytwin run` folder or a `skytwin study` folder")
    parser.add_argument("--variant", action="append", default=[], metavar="NAME:FIELD=VALUE,...",
                        help="a row with these PoseGraphOptions (repeatable)")
    parser.add_argument("--scenario", help="only the cells of this scenario")
    parser.add_argument("--jobs", type=int, default=2, help="flights run at once (default 2)")
    parser.add_argument("--json", type=Path, help="also write every row here")
    parser.add_argument("--raw-vio", action="store_true",
                        help="the flights' vo_imu.cov.csv hold the VIO's marginals alone (flown before `vo_imu` "
                             "carried its calibration drift)")
    args = parser.parse_args()
    rows = [("as flown", {}), ("default", {})] + [parse_variant(v) for v in args.variant]
    pattern = f"cells/{args.scenario or '*'}/seed_*/run"
    runs = [args.path] if (args.path / "trajectories").is_dir() else sorted(args.path.glob(pattern))
    runs = [r for r in runs if (r / "trajectories" / "vo_imu.txt").is_file() and (r / "metrics.json").is_file()]
    if not runs:
        print(f"{args.path}: no finished run with trajectories/vo_imu.txt", file=sys.stderr)
        return 2
    jobs = [(run, label, fields, args.raw_vio) for run in runs for label, fields in rows]
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        results = list(pool.map(one, jobs))
    print("| flight | row | ATE [m] | RMSE outside [m] | NEES (3 dof) | RMS up [m] | RMS horizontal [m] | "
          "ATE / min(vo_imu, gps_imu) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in results:
        outside = "–" if r["outside_faults_rmse_m"] is None else f"{r['outside_faults_rmse_m']:.2f}"
        print(f"| {r['flight']} | {r['row']} | {r['ate_m']:.2f} | {outside} | {r['nees_mean']:.1f} | "
              f"{r['rms_z_m']:.2f} | {r['rms_h_m']:.2f} | {r['ordering']:.2f} |")
    print()
    print("| scenario | row | n | " + " | ".join(KEYS) + " |")
    print("|---|---|---|" + "---|" * len(KEYS))
    for scenario in sorted({r["flight"].split("/")[0] for r in results}):
        for label, _fields in rows:
            chosen = [r for r in results if r["row"] == label and r["flight"].startswith(scenario + "/")]
            print(f"| {scenario} | {label} | {len(chosen)} | " + " | ".join(_mean_ci([r[k] for r in chosen])
                                                                      for k in KEYS) + " |")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
