"""`skytwin twin serve`: the ground twin endpoint, answering each vehicle estimate with a prediction (and
`skytwin twin replay`, `skytwin.app.cmd_twin_replay`)."""

from __future__ import annotations

import argparse
import json
import logging
import signal
import threading

log = logging.getLogger(__name__)


def add_parser(subparsers) -> argparse.ArgumentParser:
    from skytwin.app.cmd_vehicle import add_link_arguments

    p = subparsers.add_parser("twin", help="the ground-side twin", description=__doc__)
    sub = p.add_subparsers(dest="twin_verb", metavar="ACTION", required=True, help="the twin's role (ACTION --help)")
    s = sub.add_parser("serve", help="serve predictions over MAVLink")
    s.add_argument("--listen", required=True, metavar="URL", help="pymavlink connection string, e.g. "
                   "udpin:127.0.0.1:14560")
    s.add_argument("--predictor", choices=["constant-velocity", "mujoco", "setpoint"], default="constant-velocity",
                   help="how the twin predicts: the MuJoCo twin, constant velocity, or the setpoint")
    s.add_argument("--twin-options", metavar="YAML", help="TwinPredictorOptions for --predictor mujoco")
    s.add_argument("--horizon", type=float, default=0.0, help="predict this far past each estimate [s]")
    s.add_argument("--lockstep", action="store_true", help="the vehicle steps on simulation time (shared clock)")
    s.add_argument("--max-seconds", type=float, help="stop after this many wall-clock seconds")
    s.add_argument("--idle-exit", type=float, help="stop after this many seconds without a message")
    s.add_argument("--vehicle-system-id", type=int, default=1, help="the MAVLink system id of the vehicle to serve")
    add_link_arguments(s)
    s.set_defaults(func=run)
    from skytwin.app.cmd_twin_replay import add_subparser

    add_subparser(sub)
    return p


def run(args: argparse.Namespace) -> int:
    from skytwin.core.errors import LinkError
    from skytwin.twin_link.keys import resolve_key
    from skytwin.twin_link.options import TwinServerOptions
    from skytwin.twin_link.twin import TwinServer

    key = resolve_key(args.key, args.no_signing)
    try:
        options = TwinServerOptions(url=args.listen, horizon_s=args.horizon, lockstep=args.lockstep,
                                    vehicle_system_id=args.vehicle_system_id)
    except ValueError as error:
        raise LinkError(f"twin options: {error}") from None
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    from skytwin.twin.predictor import make_predictor

    twin_options = None
    if args.twin_options:
        from skytwin.core.config import load_yaml, validate
        from skytwin.twin.predictor import TwinPredictorOptions

        twin_options = validate(TwinPredictorOptions, load_yaml(args.twin_options), args.twin_options)
    with TwinServer(options, key, make_predictor(args.predictor, twin_options)) as server:
        log.info("twin: serving on %s (signing %s)", args.listen, "on" if key else "OFF")
        print(json.dumps({"ready": args.listen}), flush=True)
        try:
            summary = server.serve(stop=stop, max_wall_s=args.max_seconds, idle_exit_s=args.idle_exit)
        except KeyboardInterrupt:
            summary = server.summary()
    print(json.dumps(summary), flush=True)
    return 0
