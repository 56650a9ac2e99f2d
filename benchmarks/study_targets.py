"""The closed loop's targets over a study's seeds: one table per scenario, each target with its CI and verdict.

Reads the finished cells of a `skytwin study` folder (a partial one too: cells still running are skipped), one
closed-loop flight per seed, and per scenario label gives, over the seeds:

- the twin EKF against the graphs, per seed paired ratios of `fault_windows.max_m` (inside the fault windows) and
  `outside_faults_rmse_m`, and of `after_faults_rmse_m` (30–60 s after each window); on a scenario with camera
  faults, of `camera_fault_windows` (max and RMSE inside the camera's fault windows);
- the fault lifecycle: how long after each window the fixes are used again (`lifecycle.accepted_after_max_s`),
  the longest hold, the alarms per flight, flights that never used the fixes again;
- consistency: mean position NEES (3 dof) per method;
- predictions (`prediction`): twin / setpoint and twin / constant velocity at h = 1 s and 3 s, with the twin's
  and the setpoint's RMS [m] beside a non-causal reference: the twin EKF's own later displacement
  p̂(t+h) − p̂(t) from its trajectory file, scored the same way against the truth. It is what a predictor that
  knew the estimate's future exactly would score: the change of the estimate's own error over h (fix updates
  the vehicle then flies out) is in every predictor's score, and no predictor starting from p̂(t) foresees it;
- wind (`wind.rmse_h_10s_m_s`);
- ground strikes in flight (`scenario.flight.ground_strikes`; "—" for flights recorded before it existed).

A ratio target is met when the upper end of the Student-t 95 % CI of the per-seed ratios is within it (the
issues' rule); an absolute target likewise on the per-seed values. Under 3 seeds nothing is called met.

    .venv/bin/python benchmarks/study_targets.py STUDY_DIR [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from skytwin.study.stats import summarize

TWIN, GRAPH, NAIVE = "gps_vo_imu_twin", "gps_vo_imu", "gps_vo_imu_naive"
NEES_METHODS = ("gps_vo_imu_twin", "gps_vo_imu", "vo_imu", "gps_imu", "gps_vo_imu_naive")


def _get(tree: dict, *path):
    for key in path:
        if not isinstance(tree, dict) or tree.get(key) is None:
            return None
        tree = tree[key]
    return tree


def _ratio(a, b):
    return a / b if a is not None and b not in (None, 0) else None


def estimate_own_displacement_rms(run: Path, h: float, every_s: float = 1.0, after_s: float = 5.0) -> float | None:
    """RMS [m] of p(t+h) − p(t) (truth) against p̂(t+h) − p̂(t) (the twin EKF's trajectory), at its estimate times
    t ≥ `after_s` on the `every_s` grid with t + h ≤ the last estimate (the prediction score's times)."""
    est_path, truth_path = run / "trajectories" / f"{TWIN}.txt", run / "trajectories" / "groundtruth.txt"
    if not est_path.is_file() or not truth_path.is_file():
        return None
    est, truth = np.loadtxt(est_path, ndmin=2), np.loadtxt(truth_path, ndmin=2)
    t = est[:, 0]
    t = t[(t >= after_s - 1e-6) & (np.abs(t / every_s - np.round(t / every_s)) < 1e-3) & (t + h <= t[-1] + 1e-6)]
    if t.size == 0:
        return None

    def at(table: np.ndarray, tq: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(tq, table[:, 0], table[:, k]) for k in (1, 2, 3)], axis=1)

    error = (at(truth, t + h) - at(truth, t)) - (at(est, t + h) - at(est, t))
    return float(np.sqrt(np.mean(np.sum(error ** 2, axis=1))))


def per_seed(metrics: dict, run: Path | None = None) -> dict[str, float | None]:
    """The quantities scored per flight, from one cell's metrics.json (and, with `run`, its trajectories)."""
    m = metrics["methods"]
    twin, graph, naive = m.get(TWIN, {}), m.get(GRAPH, {}), m.get(NAIVE, {})
    row = {
        "twin/naive inside (max)": _ratio(_get(twin, "fault_windows", "max_m"), _get(naive, "fault_windows", "max_m")),
        "twin/gps_vo_imu inside (max)": _ratio(_get(twin, "fault_windows", "max_m"),
                                               _get(graph, "fault_windows", "max_m")),
        "twin/gps_vo_imu outside (RMSE)": _ratio(twin.get("outside_faults_rmse_m"), graph.get("outside_faults_rmse_m")),
        "twin/gps_vo_imu 30-60 s after (RMSE)": _ratio(twin.get("after_faults_rmse_m"),
                                                       graph.get("after_faults_rmse_m")),
        "twin/gps_vo_imu in camera-fault windows (max)": _ratio(_get(twin, "camera_fault_windows", "max_m"),
                                                                _get(graph, "camera_fault_windows", "max_m")),
        "twin/gps_vo_imu in camera-fault windows (RMSE)": _ratio(_get(twin, "camera_fault_windows", "rmse_m"),
                                                                 _get(graph, "camera_fault_windows", "rmse_m")),
        "fixes used again after a window, worst [s]": _get(twin, "lifecycle", "accepted_after_max_s"),
        "windows never recovered": _get(twin, "lifecycle", "never_accepted"),
        "longest hold [s]": _get(twin, "lifecycle", "hold_s_max"),
        "alarms per flight": _get(twin, "lifecycle", "alarms"),
    }
    for method in NEES_METHODS:
        row[f"NEES {method}"] = _get(m, method, "nees_mean")
    for h in ("1.0", "3.0"):
        p = _get(metrics, "prediction", h) or {}
        row[f"prediction {h} s: twin/setpoint"] = _ratio(p.get("twin"), p.get("setpoint"))
        row[f"prediction {h} s: twin/constant velocity"] = _ratio(p.get("twin"), p.get("constant_velocity"))
        row[f"prediction {h} s: twin [m]"] = p.get("twin")
        row[f"prediction {h} s: setpoint [m]"] = p.get("setpoint")
        row[f"prediction {h} s: the estimate's own later displacement [m] (non-causal)"] = \
            estimate_own_displacement_rms(run, float(h)) if run is not None else None
    row["wind, horizontal RMSE of 10-s means [m/s]"] = _get(metrics, "wind", "rmse_h_10s_m_s")
    strikes = _get(metrics, "scenario", "flight", "ground_strikes")  # None: flown before strikes were recorded
    row["ground strikes in flight"] = None if strikes is None else float(len(strikes))
    return row


#: quantity → (target, "≤" or "in" a range); a quantity without one is reported only
TARGETS: dict[str, tuple] = {
    "twin/naive inside (max)": (0.3, "≤"),
    "twin/gps_vo_imu inside (max)": (1.0, "≤"),
    "twin/gps_vo_imu outside (RMSE)": (1.05, "≤"),
    "twin/gps_vo_imu 30-60 s after (RMSE)": (1.2, "≤"),
    "twin/gps_vo_imu in camera-fault windows (max)": (0.5, "≤"),
    "fixes used again after a window, worst [s]": (15.0, "≤"),
    "windows never recovered": (0.0, "≤"),
    "NEES gps_vo_imu_twin": ((1.5, 6.0), "in"),
    "NEES gps_vo_imu": ((1.5, 6.0), "in"),
    "NEES vo_imu": ((1.5, 6.0), "in"),
    "prediction 1.0 s: twin/setpoint": (0.5, "≤"),
    "prediction 1.0 s: twin/constant velocity": (0.5, "≤"),
    "prediction 3.0 s: twin/setpoint": (0.5, "≤"),
    "prediction 3.0 s: twin/constant velocity": (0.5, "≤"),
    "wind, horizontal RMSE of 10-s means [m/s]": (0.5, "≤"),
}


def verdict(summary: dict, target: tuple | None) -> str:
    if target is None:
        return ""
    if summary["n"] < 3 or not all(math.isfinite(x) for x in summary["ci95"]):
        return "too few seeds"
    bound, kind = target
    lo, hi = summary["ci95"]
    ok = hi <= bound if kind == "≤" else bound[0] <= lo and hi <= bound[1]
    return "**met**" if ok else "not met"


def flights(study: Path) -> dict[str, dict[int, dict]]:
    """{label: {seed: per_seed row}} over the cells whose metrics.json exists."""
    out: dict[str, dict[int, dict]] = {}
    for label_dir in sorted(p for p in (study / "cells").iterdir() if p.is_dir()):
        for cell in sorted(label_dir.glob("seed_*"), key=lambda p: int(p.name.split("_")[1])):
            metrics = cell / "run" / "metrics.json"
            if metrics.exists():
                out.setdefault(label_dir.name, {})[int(cell.name.split("_")[1])] = \
                    per_seed(json.loads(metrics.read_text()), metrics.parent)
    return out


def _fmt(x: float) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{x:.3g}" if abs(x) < 100 else f"{x:.0f}"


def tables(rows: dict[str, dict[int, dict]]) -> tuple[str, dict]:
    lines, document = [], {}
    for label, by_seed in rows.items():
        seeds = sorted(by_seed)
        lines += [f"**{label}** ({len(seeds)} seeds: {', '.join(map(str, seeds))})", "",
                  "| quantity | mean [95 % CI] | median | worst (seed) | target | |", "|---|---|---|---|---|---|"]
        document[label] = {}
        for name in by_seed[seeds[0]]:
            values = [by_seed[s][name] for s in seeds]
            target = TARGETS.get(name)
            worst = "ratio" if name.startswith("NEES") else "max"
            s = summarize(seeds, values, worst=worst, target=3.0)
            document[label][name] = {**s, "target": target, "per_seed": dict(zip(seeds, values, strict=True))}
            bound = "" if target is None else (f"≤ {target[0]:g}" if target[1] == "≤" else
                                               f"[{target[0][0]:g}, {target[0][1]:g}]")
            lines.append(f"| {name} | {_fmt(s['mean'])} [{_fmt(s['ci95'][0])}, {_fmt(s['ci95'][1])}] | "
                         f"{_fmt(s['median'])} | {_fmt(s['worst']['value'])} ({s['worst']['seed']}) | {bound} | "
                         f"{verdict(s, target)} |")
        lines.append("")
    return "\n".join(lines), document


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("study", type=Path, help="a `skytwin study` folder")
    parser.add_argument("--json", type=Path, help="also write the summaries and per-seed values here")
    args = parser.parse_args()
    if not (args.study / "cells").is_dir():
        print(f"{args.study}: not a study folder (no cells/)", file=sys.stderr)
        return 2
    rows = flights(args.study)
    if not rows:
        print(f"{args.study}: no finished cell (no cells/*/seed_*/run/metrics.json)", file=sys.stderr)
        return 2
    text, document = tables(rows)
    print(text)
    if args.json:
        args.json.write_text(json.dumps(document, indent=1, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
