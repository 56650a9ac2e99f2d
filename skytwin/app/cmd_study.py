"""`skytwin study`: a Monte Carlo study (scenarios × seeds × options) of `skytwin run` cells, aggregated."""

from __future__ import annotations

import argparse


def add_parser(subparsers) -> argparse.ArgumentParser:
    from skytwin.core.config import shipped_names

    parser = subparsers.add_parser(
        "study", help="Monte Carlo study: `skytwin run` over scenarios × seeds, with confidence intervals",
        description="Run one `skytwin run` per scenario × seed of a study spec (local processes or Ray), each in "
        "its own staging folder renamed into OUT/cells/ when complete, then aggregate every method's metrics "
        "across seeds (mean with a Student-t 95 % CI, median, worst seed; paired twin-vs-graph ratios with a "
        "bootstrap CI and a Wilcoxon p) into OUT/study.json, study.md and study.html. Resumable: a rerun "
        "never reruns a finished cell; failed cells are retried, then reported (exit code 1).",
    )
    parser.add_argument("spec", metavar="SPEC", help="study spec YAML, or a shipped spec name "
                        f"({', '.join(shipped_names('studies'))})")
    parser.add_argument("--out", required=True, metavar="DIR", help="study folder (created, or resumed)")
    parser.add_argument("--executor", choices=("local", "ray"), default="local",
                        help="local processes (default) or Ray tasks")
    parser.add_argument("--address", metavar="auto|HOST:PORT",
                        help="Ray cluster to use (default: start a local loopback one); --executor ray only")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="cells in flight (default: the CPUs, or the Ray cluster's; one run keeps 1-1.5 cores "
                        "busy, so this keeps every core busy)")
    parser.add_argument("--allow-tuning-seeds", action="store_true",
                        help="allow seeds of the tuning set (assets/seeds.yaml); the outputs are labelled so")
    parser.add_argument("--force", action="store_true",
                        help="use a non-empty folder that is not a study, and set aside (OUT/.stale/) cells "
                        "finished from a different plan instead of refusing")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    from skytwin.study.runner import run_study

    result = run_study(args.spec, args.out, executor=args.executor, address=args.address, workers=args.workers,
                       allow_tuning_seeds=args.allow_tuning_seeds, force=args.force,
                       progress=not args.no_progress)
    print(result.summary())
    return 1 if result.failed else 0
