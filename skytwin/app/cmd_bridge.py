"""`skytwin bridge`: send a pose estimate to a PX4/ArduPilot autopilot as ODOMETRY (VIO), or only log it."""

from __future__ import annotations

import argparse
import json
import logging

log = logging.getLogger(__name__)


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("bridge", help="pose estimate → autopilot ODOMETRY", description=__doc__)
    p.add_argument("--autopilot", required=True, metavar="URL", help="pymavlink connection string of the autopilot, "
                   "e.g. udpout:127.0.0.1:14540, tcp:127.0.0.1:5760, /dev/ttyACM0,921600")
    p.add_argument("--trajectory", required=True, metavar="TUM_FILE", help="estimate trajectory to replay (TUM)")
    p.add_argument("--shadow", action="store_true", help="log what would be sent; send nothing")
    p.add_argument("--rate", type=float, default=30.0, help="ODOMETRY rate [Hz], 30–50")
    p.add_argument("--system-id", type=int, default=1, help="the autopilot's system id")
    p.add_argument("--speed", type=float, default=1.0, help="replay speed (1 = real time)")
    p.add_argument("--key", metavar="FILE", help="sign with this key (autopilot links are unsigned by default)")
    p.add_argument("--wind", metavar="CSV", help="also send this wind estimate (a run's trajectories/wind.csv) as "
                   "WIND_COV at 1 Hz; needs --origin")
    p.add_argument("--origin", metavar="LAT,LON,ALT", help="geodetic ENU origin (gps0/sensor.yaml origin): its "
                   "altitude + the estimate's up is WIND_COV wind_alt")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from skytwin.app.cmd_vehicle import parse_origin
    from skytwin.core.config import validate_flags
    from skytwin.core.errors import LinkError
    from skytwin.io.wind_csv import read_wind_csv, wind_estimates
    from skytwin.twin_link.bridge import AutopilotBridge
    from skytwin.twin_link.keys import read_key_file
    from skytwin.twin_link.options import BridgeOptions
    from skytwin.twin_link.trajectory import read_tum_estimates

    options = validate_flags(BridgeOptions, {"url": args.autopilot, "shadow": args.shadow, "rate_hz": args.rate,
                                             "system_id": args.system_id},
                             {"url": "--autopilot", "shadow": "--shadow", "rate_hz": "--rate",
                              "system_id": "--system-id"})
    key = read_key_file(args.key) if args.key else None
    origin = parse_origin(args.origin)
    if args.wind and origin is None:
        raise LinkError(f"--wind {args.wind}: needs --origin LAT,LON,ALT (WIND_COV wind_alt is an altitude)")
    winds = wind_estimates(read_wind_csv(args.wind)) if args.wind else []
    estimates = read_tum_estimates(args.trajectory)
    with AutopilotBridge(options, key, origin_altitude_m=origin.altitude if origin else None) as bridge:
        bridge.run(estimates, speed=args.speed, winds=winds)
    print(json.dumps({"sent_odometry": bridge.sent_odometry, "sent_wind": bridge.sent_wind,
                      "reset_counter": bridge.reset_counter,
                      "shadow": args.shadow, "telemetry": sorted(bridge.telemetry)}))
    return 0
