"""`skytwin generate`: fly a scenario and write its EuRoC + TUM dataset."""

from __future__ import annotations

import argparse


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "generate", help="fly a scenario and write its dataset (EuRoC + TUM)",
        description="Fly a scenario on truth in the simulator and write its dataset: mav0/ (cam0, depth0, imu0, "
        "gps0, mag0, baro0, setpoint0, actuator0, ground truth), truth/ and tum/. Atomic; refuses an existing "
        "--out without --force.",
    )
    parser.add_argument("--scenario", required=True, metavar="NAME|FILE",
                        help="a shipped scenario (default, paper, hover, aggressive, gps-outage, high-altitude) "
                        "or a YAML file")
    parser.add_argument("--out", required=True, metavar="DIR", help="dataset folder to create")
    parser.add_argument("--duration", type=float, metavar="S", help="truncate the scenario to S seconds")
    parser.add_argument("--seed", type=int, metavar="N", help="replace the scenario's seed")
    parser.add_argument("--force", action="store_true", help="replace an existing --out")
    parser.add_argument("--no-camera", action="store_true", help="skip RGB-D rendering (IMU/GPS/mag/baro only)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    from skytwin.flight.generate import generate

    result = generate(args.scenario, args.out, duration_s=args.duration, seed=args.seed, force=args.force,
                      progress=not args.no_progress, camera=False if args.no_camera else None)
    print(result.summary())
    return 0
