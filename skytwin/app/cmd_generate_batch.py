"""`skytwin generate-batch`: many varied sequences from one batch spec, on local processes or Ray."""

from __future__ import annotations

import argparse


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "generate-batch", help="domain-randomised batch of datasets from one spec (local processes or Ray)",
        description="Draw COUNT varied scenarios from a batch spec (time of day, textures and colours, object "
        "placement, wind, vehicle errors, GPS quality and faults, IMU grade, camera settings, trajectory) and "
        "generate one dataset folder per sequence plus OUT/manifest.json (seeds, variation, checksums, timing). "
        "Resumable: a rerun skips finished sequences after verifying their checksums and never overwrites them; "
        "failed sequences are retried and reported (exit code 1).",
    )
    parser.add_argument("spec", metavar="SPEC", help="batch spec YAML, or a shipped spec name (example)")
    parser.add_argument("--out", required=True, metavar="DIR", help="batch folder (created, or resumed)")
    parser.add_argument("--executor", choices=("local", "ray"), default="local",
                        help="local processes (default) or Ray tasks")
    parser.add_argument("--address", metavar="auto|HOST:PORT",
                        help="Ray cluster to use (default: start a local loopback one); --executor ray only")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="sequences in flight (default: the CPUs, or the Ray cluster's, halved when the camera "
                        "is on: one camera sequence keeps two cores busy)")
    parser.add_argument("--verify", choices=("full", "quick"), default="full",
                        help="re-hash finished sequences before skipping them (full, default) or only check "
                        "their SHA256SUMS and file presence (quick)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    from skytwin.batch.runner import generate_batch

    result = generate_batch(args.spec, args.out, executor=args.executor, address=args.address,
                            workers=args.workers, verify=args.verify, progress=not args.no_progress)
    print(result.summary())
    return 1 if result.failed else 0
