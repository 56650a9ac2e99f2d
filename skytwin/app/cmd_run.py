"""`skytwin run`: the main job — one closed-loop flight, every method on its sensor streams, a report."""

from __future__ import annotations

import argparse


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "run", help="the main job: closed-loop flight, all estimators, the twin over MAVLink, report",
        description="Fly ONE closed-loop flight recording its dataset, with every estimator online: the VIO on the "
        "rendered RGB-D frames and the IMU, the GPS/VIO pose graphs (gps_vo_imu, gps_vo_imu_naive), and the "
        "twin EKF (gps_vo_imu_twin) on the --measurement (default: the raw GPS fixes) and the twin, which "
        "runs in its own process over the signed MAVLink link; the controller flies on gps_vo_imu_twin, never"
        " on truth. Then gps_imu on the recorded streams, evaluation, and report.md, report.html, "
        "metrics.json, trajectories/ and dataset/ under --out. Work happens in OUT.partial/ (marked "
        "INCOMPLETE) and is renamed to OUT only when everything is done.",
    )
    parser.add_argument("--scenario", default="default", help="shipped scenario name or YAML path (default: default)")
    parser.add_argument("--out", default="out/run", help="output folder (default: out/run; replaced if it holds an "
                        "earlier run)")
    parser.add_argument("--duration", type=float, default=None, metavar="S",
                        help="truncate the scenario to S simulated seconds (default: its full length; the default "
                        "scenario's 125 s take about 2-3 min on 2 cores)")
    parser.add_argument("--seed", type=int, help="replace the scenario's seed")
    parser.add_argument("--measurement", choices=("gps_vo_imu_naive", "gps_vo_imu", "gps_fixes"),
                        default="gps_fixes",
                        help="the twin EKF's measurement: the raw GPS fixes with a receiver-bias state in the EKF "
                        "(default: its fault holds end), the paper's multimodal estimate, or our robust pose graph")
    parser.add_argument("--dataset", choices=("png", "none"), default="png",
                        help="png (default): record the dataset with its images; none: no images (trajectories, "
                        "metrics, figures and the small sensor CSVs only, a few %% of the disk; the same numbers)")
    parser.add_argument("--realtime", action="store_true", help="pace the flight (every online estimator and the "
                        "link) at sensor rate")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument("--strict", action="store_true", help="refuse (instead of warning about) GPS fault or "
                        "outage windows outside the flight and a --duration longer than the mission")
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from skytwin.core.mission_checks import check_mission
    from skytwin.core.scenario import load_scenario
    from skytwin.flight.run import RunOptions, run, summary_table

    scenario = load_scenario(args.scenario)
    source = f"scenario {args.scenario!r}"
    if args.strict:
        check_mission(scenario, args.duration, source, strict=True)
    else:  # `run` itself warns about, and clamps, an over-long --duration
        flown = None if args.duration is None else min(args.duration, scenario.duration_s)
        check_mission(scenario, flown, source)
    result = run(RunOptions(scenario=args.scenario, out=Path(args.out), duration_s=args.duration, seed=args.seed,
                            realtime=args.realtime, progress=not args.no_progress,
                            measurement=args.measurement, dataset=args.dataset))
    print()
    print(summary_table(result.metrics))
    timing = result.metrics.get("timing", {})
    print(f"\nwall {timing.get('total_s', 0):.0f} s (" + ", ".join(f"{k.removesuffix('_s')} {v:.0f} s"
          for k, v in timing.items() if k not in ("total_s", "eval_s") and not k.startswith("realtime")) + ")")
    print(f"report: {result.report_html.absolute()}\n        {result.report_md.absolute()}")
    return 0
