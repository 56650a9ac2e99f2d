"""`skytwin twin-fuse`: the twin EKF (`gps_vo_imu_twin`) replayed over a dataset and a multi-sensor estimate."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("twin-fuse", help="twin EKF over a dataset (replay mode)", description=__doc__)
    p.add_argument("--dataset", required=True, type=Path, help="dataset folder (reads mav0/imu0 and setpoint0)")
    p.add_argument("--measurement", required=True, type=Path,
                   help="the multi-sensor estimate: a TUM file (+ .cov.csv), e.g. skytwin fuse's gps_vo_imu_naive")
    p.add_argument("--out", required=True, type=Path, help="output TUM trajectory (+ .cov.csv, .decisions.csv)")
    p.add_argument("--force", action="store_true", help="replace existing output files")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from skytwin.core.errors import FusionError
    from skytwin.fusion.twin_ekf import records_csv_text
    from skytwin.io.marker import make_output_dir
    from skytwin.io.output_files import claim_output_files, sidecars
    from skytwin.io.trajectory import read_estimates, write_tum_estimates
    from skytwin.twin.replay import twin_replay

    make_output_dir(args.out.parent, "twin-fuse")
    claim_output_files(sidecars(args.out, ".cov.csv", ".decisions.csv"), args.force)
    measurement = read_estimates(str(args.measurement))
    if not measurement:
        raise FusionError(f"--measurement {args.measurement}: no estimates")
    result = twin_replay(args.dataset, measurement)
    write_tum_estimates(args.out, result.causal)
    args.out.with_name(args.out.stem + ".decisions.csv").write_text(records_csv_text(result.records))
    counts: dict[str, int] = {}
    for r in result.records:
        counts[r.decision] = counts.get(r.decision, 0) + 1
    print(json.dumps({"out": str(args.out), "estimates": len(result.causal), "decisions": counts,
                      "twin": result.twin_stats}))
    return 0
