"""`skytwin eval`: score trajectories against a dataset's truth; write metrics.json and plots."""

from __future__ import annotations

import argparse


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "eval", help="score trajectories against truth (ATE, RPE, NEES, fault windows) into metrics.json",
        description="Score TUM trajectories (method name = file stem; a NAME.cov.csv beside each gives NEES) "
        "against the dataset's ground truth, and inside the fault windows of gps0/faults.csv and cam0/faults.csv. "
        "ATE is evo's APE translation RMSE, unaligned "
        "for a method in world ENU, SE(3)-aligned for one in its own gauge (VIO alone). Our methods declare "
        "their frame (vo_imu: gauge; gps_imu, gps_vo_imu, gps_vo_imu_naive, gps_vo_imu_twin: ENU); give any "
        "other trajectory's with --frame NAME=enu|gauge.",
    )
    parser.add_argument("dataset", metavar="DATASET", help="dataset folder (with mav0/ and its ground truth)")
    parser.add_argument("trajectories", nargs="+", metavar="TRAJ", help="TUM trajectory files")
    parser.add_argument("--out", required=True, metavar="FILE", help="metrics.json to write")
    parser.add_argument("--plot", metavar="DIR", help="also write plots into DIR")
    parser.add_argument("--frame", action="append", metavar="NAME=enu|gauge",
                        help="the frame of trajectory NAME (file stem) when it is not one of skytwin's methods")
    parser.add_argument("--allow-partial", action="store_true",
                        help="score a trajectory even when it or the truth is covered less than 90 %% "
                        "(the coverage is in metrics.json and the output flags it)")
    parser.add_argument("--force", action="store_true", help="replace an existing --out")
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    import json
    import logging
    from pathlib import Path

    from skytwin.core.errors import EvalError
    from skytwin.core.methods import parse_frames
    from skytwin.eval.coverage import MIN_COVERAGE, partial_methods
    from skytwin.eval.evaluate import evaluate
    from skytwin.eval.plot_dir import prepare_plot_dir
    from skytwin.io.atomic import write_text_atomic
    from skytwin.io.output_files import claim_output_files

    claim_output_files([args.out], args.force)
    plot_dir = prepare_plot_dir(args.plot) if args.plot else None  # before anything is written
    document, results = evaluate(args.dataset, args.trajectories, parse_frames(args.frame),
                                 min_coverage=None if args.allow_partial else MIN_COVERAGE)
    partial = partial_methods(document["methods"])
    if partial:
        document["partial_methods"] = partial
    out = Path(args.out)
    write_text_atomic(out, json.dumps(document, indent=2) + "\n", EvalError)
    for name, m in document["methods"].items():
        print(f"{name}: ATE {m['ate_m']} m (aligned {m['ate_aligned_m']} m), RPE 1 m {m['rpe_1m']}, "
              f"10 m {m['rpe_10m']}, NEES {m['nees_mean']}, {m['poses_matched']} poses matched "
              f"({m['trajectory_coverage']:.0%} of the file, {m['truth_coverage']:.0%} of the truth)"
              + (" PARTIAL" if name in partial else ""))
    if partial:
        logging.getLogger("skytwin.eval").warning("partial scores (coverage below %.0f %%): %s", 100 * MIN_COVERAGE,
                                                  ", ".join(partial))
    if plot_dir is not None:
        from skytwin.eval.plots import plot_results

        windows = [(f[0], f[1]) for f in document["scenario"]["faults"]]
        try:
            paths = plot_results(results, windows, plot_dir)
        except OSError as error:
            raise EvalError(f"--plot {plot_dir}: cannot write the plots ({error.strerror or error})") from None
        for path in paths:
            print(f"plot: {path}")
    return 0
