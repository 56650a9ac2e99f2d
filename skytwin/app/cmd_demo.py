"""`skytwin demo`: render the playground along a flight path; frames and a contact sheet."""

from __future__ import annotations

import argparse


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "demo", help="render the playground along a flight path (frames + contact sheet)",
        description="Fly the RGB-D camera along a lap of the running track at 3-8 m, then climb to 30 m; "
        "write colour PNGs, 16-bit depth PNGs (1000 per metre) and contact_sheet.png.")
    parser.add_argument("--out", default="out/demo", help="output folder (default: out/demo)")
    parser.add_argument("--frames", type=int, default=200, help="number of 20 Hz frames (default: 200)")
    parser.add_argument("--seed", type=int, default=0, help="scene and camera seed (default: 0)")
    parser.add_argument("--force", action="store_true", help="replace a non-empty --out")
    parser.set_defaults(func=_run)
    return parser


def _run(args: argparse.Namespace) -> int:
    from skytwin.flight.demo import run_demo

    if args.frames < 1:
        raise SystemExit("skytwin demo: error: --frames must be at least 1")
    result = run_demo(args.out, frames=args.frames, seed=args.seed, force=args.force)
    print(f"{result.frames} frames in {result.seconds:.1f} s; contact sheet: {result.contact_sheet}")
    return 0
