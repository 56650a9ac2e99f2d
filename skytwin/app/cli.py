"""The `skytwin` command: a thin argparse shell over the stages' task functions.

Each verb lives in its own module under skytwin.app (imported lazily, so `skytwin --help` is fast)
and exposes `add_parser(subparsers)` returning the parser with `func` set. Only this module turns
SkytwinError into an exit code.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from skytwin.app.signals import Terminated, install_sigterm_handler
from skytwin.core.errors import SkytwinError

#: verb modules, in the order `--help` lists them
VERB_MODULES: list[str] = [
    "skytwin.app.cmd_demo",
    "skytwin.app.cmd_scene",
    "skytwin.app.cmd_vehicle",
    "skytwin.app.cmd_twin",
    "skytwin.app.cmd_twin_fuse",
    "skytwin.app.cmd_bridge",
    "skytwin.app.cmd_generate",
    "skytwin.app.cmd_fuse",
    "skytwin.app.cmd_eval",
    "skytwin.app.cmd_vio",
    "skytwin.app.cmd_generate_batch",
    "skytwin.app.cmd_run",
    "skytwin.app.cmd_study",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="skytwin",
        description="Headless CPU-only digital twin for small drones: rendered RGB-D, MuJoCo flight, "
        "IMU/GPS, VIO, GPS fusion and a MAVLink twin link.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    subparsers = parser.add_subparsers(dest="verb", metavar="VERB", required=True,
                                       help="what to do (VERB --help for its options)")
    for name in VERB_MODULES:
        importlib.import_module(name).add_parser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO, format="%(levelname)s %(name)s: %(message)s"
    )
    from skytwin.io.marker import set_command  # skytwin.io pulls numpy: not for `--help`

    set_command(list(sys.argv[1:] if argv is None else argv))
    install_sigterm_handler()
    try:
        return int(args.func(args) or 0)
    except SkytwinError as error:
        print(f"skytwin {args.verb}: error: {error}", file=sys.stderr)
        return 2
    except Terminated:
        print(f"skytwin {args.verb}: terminated (SIGTERM); partial output removed or marked", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print(f"skytwin {args.verb}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
