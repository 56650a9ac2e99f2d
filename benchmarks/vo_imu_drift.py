"""`vo_imu`'s NEES in its own gauge, with the VIO's marginals alone and with the drift its calibration allows.

For each finished `skytwin run` folder (a study's cells: STUDY/cells/*/seed_*/run, or one run folder) the flight's
`trajectories/vo_imu.txt` is scored by skytwin's evaluation (NEES, 3 dof, anchored at the VIO's first pose) twice:
with the VIO's marginals alone, and with `calibration_drift_variance` at the given horizontal drift per metre
(`--horizontal`, repeatable; the climb per metre is `PoseGraphOptions.vo_imu_climb_per_m`, the VIO's calibration
prior). Flights flown before `vo_imu` carried the drift hold the marginals alone (`--raw-vio`); otherwise the drift
is taken off first. Per scenario: mean, Student-t 95 % CI and median over the flights.

    .venv/bin/python benchmarks/vo_imu_drift.py STUDY [--raw-vio] [--horizontal 0.004 --horizontal 0.005]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy import stats

from skytwin.core.measurements import PoseEstimate
from skytwin.eval.evaluate import evaluate
from skytwin.fusion.options import PoseGraphOptions
from skytwin.fusion.run import calibration_drift_variance, without_calibration_drift
from skytwin.fusion.vio_track import VioTrack
from skytwin.io.trajectory import read_estimates, write_tum_estimates


def gauge_nees(run: Path, estimates: list[PoseEstimate], extra_var: np.ndarray) -> float:
    """Mean NEES of `estimates` with `extra_var` (N×3, x y z [m²]) added to their position variances."""
    out = []
    for e, var in zip(estimates, extra_var, strict=True):
        cov = np.array(e.covariance, dtype=float)
        cov[[0, 1, 2], [0, 1, 2]] += var
        out.append(PoseEstimate(e.t, e.position_world, e.quat_wxyz, cov))
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "vo_imu.txt"
        write_tum_estimates(path, out)
        return float(evaluate(run / "dataset", [path])[0]["methods"]["vo_imu"]["nees_mean"])


def one_flight(run: Path, raw_vio: bool, horizontals: list[float]) -> dict[str, float]:
    estimates = read_estimates(run / "trajectories" / "vo_imu.txt")
    track = VioTrack.from_estimates(estimates)
    if not raw_vio:  # back to the marginals: the drift is added below at each setting
        track = without_calibration_drift(track)
        estimates = [PoseEstimate(e.t, e.position_world, e.quat_wxyz, c) for e, c in
                     zip(estimates, track.cov, strict=True)]
    row = {"marginals": gauge_nees(run, estimates, np.zeros((len(estimates), 3)))}
    for h in horizontals:
        drift = calibration_drift_variance(track, PoseGraphOptions(vo_imu_horizontal_drift_per_m=h))
        row[f"drift {h:g}"] = gauge_nees(run, estimates, drift)
    return row


def summary(values: list[float]) -> str:
    v = np.array(values, dtype=float)
    if len(v) < 2:
        return f"{v.mean():.2f}"
    half = float(stats.t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / np.sqrt(len(v)))
    return f"{v.mean():.2f} [{v.mean() - half:.2f}, {v.mean() + half:.2f}], median {np.median(v):.2f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("path", type=Path, help="a `skytwin run` folder or a `skytwin study` folder")
    parser.add_argument("--raw-vio", action="store_true",
                        help="the flights' vo_imu.cov.csv hold the VIO's marginals alone (flown before `vo_imu` "
                             "carried its calibration drift)")
    parser.add_argument("--horizontal", type=float, action="append", metavar="M_PER_M",
                        help="horizontal drift per metre of path (repeatable; default: today's option)")
    args = parser.parse_args()
    horizontals = args.horizontal or [PoseGraphOptions().vo_imu_horizontal_drift_per_m]
    runs = [args.path] if (args.path / "trajectories").is_dir() else sorted(args.path.glob("cells/*/seed_*/run"))
    runs = [r for r in runs if (r / "trajectories" / "vo_imu.txt").is_file() and (r / "metrics.json").is_file()]
    if not runs:
        print(f"{args.path}: no finished run with trajectories/vo_imu.txt", file=sys.stderr)
        return 2
    rows = {r: one_flight(r, args.raw_vio, horizontals) for r in runs}
    columns = list(next(iter(rows.values())))
    print("| flight | " + " | ".join(f"NEES, {c}" for c in columns) + " |")
    print("|---|" + "---|" * len(columns))
    for run, row in rows.items():
        print(f"| {'/'.join(run.parts[-3:-1])} | " + " | ".join(f"{row[c]:.2f}" for c in columns) + " |")
    print()
    print("| scenario | n | " + " | ".join(f"NEES, {c}" for c in columns) + " |")
    print("|---|---|" + "---|" * len(columns))
    for scenario in sorted({r.parts[-3] for r in rows}):
        chosen = [row for r, row in rows.items() if r.parts[-3] == scenario]
        print(f"| {scenario} | {len(chosen)} | " + " | ".join(summary([row[c] for row in chosen]) for c in columns)
              + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
