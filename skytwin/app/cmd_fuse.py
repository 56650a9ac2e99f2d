"""`skytwin fuse`: GPS fusion of a dataset into an ENU body trajectory (TUM + `.cov.csv`)."""

from __future__ import annotations

import argparse

from skytwin.core.methods import FUSE_MODES as MODES


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "fuse", help="GPS fusion (gps_imu, vo_imu, gps_vo_imu, gps_vo_imu_naive) into an ENU trajectory",
        description="Fuse a dataset's sensors into the causal ENU body trajectory --out (TUM, with NAME.cov.csv "
        "beside it; pose-graph modes also write NAME.fixes.csv, one GPS decision per fix). vo_imu and "
        "gps_vo_imu* run the VIO themselves unless --vio gives its output. Reads only mav0/imu0, gps0 "
        "(and cam0/depth0 for the VIO); never the truth. A dataset holds no ground ranges (`skytwin run` "
        "measures them from the depth images in flight and gives them to its gps_vo_imu), so gps_vo_imu "
        "here runs without them.",
    )
    parser.add_argument("dataset", metavar="DATASET", help="dataset folder (with mav0/)")
    parser.add_argument("--mode", required=True, choices=MODES, help="which fusion to run (see the verb's description)")
    parser.add_argument("--out", required=True, metavar="TRAJ", help="causal trajectory to write (TUM)")
    parser.add_argument("--smoothed-out", metavar="FILE", help="also write the final smoothed trajectory")
    parser.add_argument("--vio", metavar="TRAJ", help="a VIO trajectory (TUM + .cov.csv, as `skytwin vio` writes it) "
                        "instead of running it; a run's trajectories/vo_imu.txt also carries the drift its "
                        "calibration allows, which the graphs would count as VIO noise")
    parser.add_argument("--gps-bias-share", type=float, metavar="F",
                        help="gps_imu and gps_vo_imu: share of the receiver's eph²/epv² that is a slow bias, in "
                        "(0, 1) (default: estimated from the log)")
    parser.add_argument("--gps-bias-tau", type=float, metavar="S",
                        help="gps_imu and gps_vo_imu: correlation time of that bias [s] (default 120)")
    parser.add_argument("--nonholonomic-sigma", type=float, metavar="M_S",
                        help="gps_imu on a wheeled ground vehicle (body x forward): 1-σ [m/s] of its sideways and "
                        "vertical body velocity, which a car on a road keeps near zero (e.g. 0.2); default: off, "
                        "as for a drone")
    parser.add_argument("--force", action="store_true", help="replace existing output files")
    parser.set_defaults(func=run)
    return parser


def _vio_track(args):
    from skytwin.fusion.vio_track import VioTrack

    if args.vio:
        return VioTrack.read(args.vio)
    from skytwin.vio.runner import run_dataset

    run = run_dataset(args.dataset)
    return VioTrack.from_estimates(run.estimates)


def _gps_error_update(args, flags: tuple[tuple[str, str, object, str], ...]) -> dict:
    """Option updates from the receiver-model flags given; a bad value is a one-line error naming the flag."""
    from skytwin.core.errors import ConfigError

    update = {}
    for flag, key, ok, expected in flags:
        value = getattr(args, flag[2:].replace("-", "_"))
        if value is None:
            continue
        if not (value == value and ok(value)):  # NaN fails the first test
            raise ConfigError(f"{flag} {value!r}: must be {expected}")
        update[key] = float(value)
    if args.gps_bias_share is not None:
        update["gps_error_model"] = "fixed"
    return update


_RECEIVER_FLAGS = (("--gps-bias-share", "gps_bias_fraction", lambda v: 0 < v < 1, "in (0, 1)"),
                   ("--gps-bias-tau", "gps_bias_tau_s", lambda v: v > 0, "> 0 s"))


def _gps_imu_options(args):
    """GpsImuOptions from the flags."""
    from skytwin.fusion.options import GpsImuOptions

    return GpsImuOptions(**_gps_error_update(args, (*_RECEIVER_FLAGS, (
        "--nonholonomic-sigma", "nonholonomic_sigma_m_s", lambda v: v > 0, "> 0 m/s"))))


def _graph_options(args):
    """PoseGraphOptions from the receiver-model flags (the robust graph's bias model; the naive graph has none)."""
    from skytwin.fusion.options import PoseGraphOptions

    return PoseGraphOptions(**_gps_error_update(args, _RECEIVER_FLAGS))


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from skytwin.core.errors import FusionError
    from skytwin.fusion import run as fusion_run
    from skytwin.io.atomic import write_text_atomic
    from skytwin.io.output_files import claim_output_files, sidecars
    from skytwin.io.trajectory import write_tum_estimates

    claim_output_files([*sidecars(args.out, ".cov.csv", ".fixes.csv"), *sidecars(args.smoothed_out, ".cov.csv")],
                       args.force)
    if args.mode == "gps_imu":
        result = fusion_run.fuse_gps_imu(args.dataset, _gps_imu_options(args))
    else:
        vio = _vio_track(args)
        if args.mode != "vo_imu":  # a GPS cut short is named here, not later as "the GPS never moved"
            from skytwin.fusion.overlap import require_overlap

            gps = fusion_run.gps_track(args.dataset)
            require_overlap(vio.t, gps.t, vio.source, "the GPS fixes")  # shifted --vio times: the --vio file
            require_overlap(gps.t, vio.t, str(Path(args.dataset) / "mav0" / "gps0" / "data.csv"), "the VIO track")
        if args.mode == "vo_imu":
            result = fusion_run.vo_imu_in_enu(args.dataset, vio)
        else:
            result = fusion_run.fuse_pose_graph(args.dataset, vio, robust=args.mode == "gps_vo_imu",
                                                options=_graph_options(args))
    if args.mode == "gps_imu":
        fusion_run.check_coverage(result, *result.report["covers_s"])
    else:
        fusion_run.check_coverage(result, float(vio.t[0]), float(vio.t[-1]))
    write_tum_estimates(args.out, result.causal)
    if args.smoothed_out and result.smoothed:
        write_tum_estimates(args.smoothed_out, result.smoothed)
    elif args.smoothed_out:
        write_tum_estimates(args.smoothed_out, result.causal)
    if result.fixes:
        out = Path(args.out)
        path = out.with_name(out.stem + ".fixes.csv")
        write_text_atomic(path, fusion_run.fixes_csv_text(result.fixes), FusionError)
    print(f"{result.mode}: {len(result.causal)} poses → {args.out}; " +
          ", ".join(f"{k}={v}" for k, v in result.report.items()))
    return 0
