"""`skytwin vehicle`: replay a dataset or trajectory in real time as a live vehicle on the MAVLink link."""

from __future__ import annotations

import argparse
import json
import logging

log = logging.getLogger(__name__)


def add_link_arguments(parser: argparse.ArgumentParser) -> None:
    """--key / --no-signing, shared by the link verbs."""
    parser.add_argument("--key", metavar="FILE", help="MAVLink 2 signing key file (else $SKYTWIN_LINK_KEY, else "
                        "~/.config/skytwin/link.key, created on first use)")
    parser.add_argument("--no-signing", action="store_true", help="send and accept unsigned MAVLink (explicit opt-out)")


def parse_origin(text: str | None):
    from skytwin.core.errors import LinkError
    from skytwin.twin_link.options import GeoOriginOptions

    if text is None:
        return None
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
        return GeoOriginOptions(latitude=lat, longitude=lon, altitude=alt)
    except ValueError:
        raise LinkError(f"--origin {text!r}: expected LAT,LON,ALT in degrees, degrees, metres") from None


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("vehicle", help="replay a dataset as a live vehicle over MAVLink",
                              description=__doc__)
    p.add_argument("--connect", required=True, metavar="URL", help="pymavlink connection string, e.g. "
                   "udpout:127.0.0.1:14560")
    p.add_argument("--dataset", metavar="DIR", help="EuRoC-layout dataset: IMU, setpoints, geodetic origin")
    p.add_argument("--trajectory", metavar="TUM_FILE", help="estimate trajectory (TUM, ENU body pose; "
                   "NAME.cov.csv beside it); default: the dataset's only trajectories/*.txt")
    p.add_argument("--origin", metavar="LAT,LON,ALT", help="geodetic ENU origin for GLOBAL_POSITION_INT "
                   "(default: the dataset's gps0/sensor.yaml)")
    p.add_argument("--component-id", type=int, default=1, help="1 = standing in for the autopilot (default), "
                   "197 = onboard computer beside a real autopilot")
    p.add_argument("--system-id", type=int, default=1, help="this vehicle's MAVLink system id")
    p.add_argument("--speed", type=float, default=1.0, help="replay speed (1 = real time)")
    p.add_argument("--lockstep", action="store_true", help="step on simulation time, waiting for the twin's "
                   "answer to each estimate (deterministic, offline)")
    p.add_argument("--no-imu", action="store_true", help="do not send HIGHRES_IMU")
    p.add_argument("--predictions-out", metavar="FILE", help="write the twin's predictions as TUM")
    p.add_argument("--answer-timeout", type=float, default=5.0, metavar="S",
                   help="with --predictions-out: fail (exit 2) when the twin has not answered for S seconds "
                   "(default 5)")
    add_link_arguments(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from skytwin.core.errors import LinkError
    from skytwin.twin_link.keys import resolve_key
    from skytwin.twin_link.options import VehicleLinkOptions
    from skytwin.twin_link.replay import load_replay
    from skytwin.twin_link.vehicle import VehicleLink, merge_streams

    if args.speed <= 0:
        raise LinkError(f"--speed {args.speed}: must be > 0")
    if not args.answer_timeout > 0:
        raise LinkError(f"--answer-timeout {args.answer_timeout}: must be > 0 seconds")
    inputs = load_replay(args.dataset, args.trajectory)
    origin = parse_origin(args.origin) or inputs.origin
    key = resolve_key(args.key, args.no_signing)
    try:
        options = VehicleLinkOptions(url=args.connect, system_id=args.system_id, component_id=args.component_id,
                                     origin=origin, lockstep=args.lockstep,
                                     answer_timeout_s=args.answer_timeout if args.predictions_out else None)
    except ValueError as error:
        raise LinkError(f"vehicle options: {error}") from None
    stream = merge_streams(inputs.estimates, inputs.setpoints, [] if args.no_imu else inputs.imu)
    log.info("vehicle: %d estimates, %d setpoints, %d IMU samples → %s (signing %s)", len(inputs.estimates),
             len(inputs.setpoints), 0 if args.no_imu else len(inputs.imu), args.connect, "on" if key else "OFF")
    with VehicleLink(options, key) as link:
        if args.lockstep:
            link.run_lockstep(stream)
        else:
            link.run_realtime(stream, speed=args.speed)
    if args.predictions_out:
        with open(args.predictions_out, "w") as handle:
            for p in link.predictions:
                w, x, y, z = p.quat_wxyz
                px, py, pz = p.position_world
                handle.write(f"{p.t:.6f} {px:.6f} {py:.6f} {pz:.6f} {x:.9f} {y:.9f} {z:.9f} {w:.9f}\n")
    summary = {"sent_estimates": link.sent_estimates, "predictions": len(link.predictions),
               "no_prediction": link.no_prediction, "counters": link.endpoint.counters.as_dict(),
               "timesync": {"offset_s": link.timesync.offset_s, "rtt_s": link.timesync.rtt_s}}
    print(json.dumps(summary))
    return 0
