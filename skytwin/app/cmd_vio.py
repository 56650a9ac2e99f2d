"""`skytwin vio`: run the tightly coupled VIO over a dataset and write its causal trajectory."""

from __future__ import annotations

import argparse


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "vio", help="visual-inertial odometry over a dataset (ORB + GTSAM fixed-lag smoother)",
        description="Run the tightly coupled VIO over an EuRoC-style dataset (mav0/cam0 + depth0 + imu0). "
        "--out gets the causal estimate (TUM: body pose in a gravity-aligned world frame, origin and yaw of the "
        "first keyframe), one row per keyframe from start to end, and OUT.cov.csv beside it; with the online "
        "calibration switched on (--config: calibration: {time_offset: true, extrinsic_rotation: true}) also "
        "OUT.calibration.csv, one row per solve. Never reads truth.",
    )
    parser.add_argument("dataset", metavar="DATASET", help="dataset folder (holding mav0/)")
    parser.add_argument("--out", required=True, metavar="FILE", help="causal TUM trajectory to write")
    parser.add_argument("--smoothed-out", metavar="FILE", help="also write the final smoothed keyframe poses")
    parser.add_argument("--mode", choices=("vio", "vo"), default="vio",
                        help="vio (default): camera + IMU; vo: camera only (IMU for the first attitude only)")
    parser.add_argument("--config", metavar="YAML", help="VioConfig overrides (frontend/keyframes/backend/...)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--force", action="store_true", help="replace existing output files")
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from skytwin.core.config import load_yaml
    from skytwin.core.errors import ConfigError
    from skytwin.core.measurements import PoseEstimate
    from skytwin.io.calibration_csv import calibration_path, write_calibration_csv
    from skytwin.io.euroc import EurocReader
    from skytwin.io.output_files import claim_output_files, sidecars
    from skytwin.io.trajectory import write_tum_estimates
    from skytwin.vio.calibration import calibration_table
    from skytwin.vio.options import VioConfig
    from skytwin.vio.runner import run_dataset

    claim_output_files([*sidecars(args.out, ".cov.csv", ".calibration.csv"),
                        *sidecars(args.smoothed_out, ".cov.csv")], args.force)
    overrides = load_yaml(args.config) or {} if args.config else {}
    if not isinstance(overrides, dict):
        raise ConfigError(f"--config {args.config}: expected a YAML mapping, got {type(overrides).__name__}")
    overrides = {str(k): v for k, v in overrides.items()}
    overrides["mode"] = args.mode
    config = VioConfig.from_euroc(EurocReader(args.dataset),
                                  overrides_source=f"--config {args.config}" if args.config else None, **overrides)
    result = run_dataset(args.dataset, config=config, progress=not args.no_progress)
    write_tum_estimates(args.out, result.estimates)
    if args.smoothed_out:
        cov = {round(e.t, 9): e.covariance for e in result.estimates}
        smoothed = [PoseEstimate(t, p, q, cov.get(round(t, 9), np.full((6, 6), np.nan)), status="smoothed")
                    for t, p, q in result.smoothed]
        write_tum_estimates(args.smoothed_out, smoothed)
    if result.calibration is not None and result.calibration.enabled:
        write_calibration_csv(calibration_path(args.out), *calibration_table(result.calibration))
    s = result.stats
    print(f"{args.out}: {len(result.estimates)} keyframes over {result.duration_s:.1f} s in {result.wall_s:.1f} s "
          f"(real-time factor {result.real_time_factor:.2f}); status {s.status_counts}; re-inits {s.reinits}; "
          f"skipped {s.skipped or 'none'}")
    return 0
