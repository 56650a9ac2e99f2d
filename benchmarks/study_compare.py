"""Two `skytwin study` folders compared seed by seed: the same scenarios and seeds flown by two versions of the code
(or two option sets), per scenario and method the paired ratio NEW / OLD of each metric.

For each scenario label and seed finished in both folders, each method's metrics.json metrics (the study's own
list, `skytwin.study.aggregate.METRICS`, plus `top`-level `prediction` and `wind`) are paired: median of the
per-seed ratios NEW / OLD with its bootstrap 95 % CI and the Wilcoxon p (`skytwin.study.stats.paired`), beside
each side's mean. A ratio under 1 means NEW is lower (better, for an error). Seeds only one side has are left
out and counted.

    .venv/bin/python benchmarks/study_compare.py OLD_STUDY NEW_STUDY [--methods gps_vo_imu_twin,vo_imu]
        [--metrics ate_m,outside_faults_rmse_m]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from skytwin.study.aggregate import METRICS, metric_value
from skytwin.study.stats import paired

DEFAULT_METRICS = ("ate_m", "fault_windows.max_m", "outside_faults_rmse_m", "after_faults_rmse_m", "nees_mean",
                   "lifecycle.accepted_after_max_s", "lifecycle.hold_s_max")
TOP_LEVEL = ("prediction.1.0.twin", "prediction.1.0.setpoint", "prediction.3.0.twin", "prediction.3.0.setpoint",
             "wind.rmse_h_10s_m_s")


def finished_runs(study: Path) -> dict[tuple[str, int], dict]:
    """{(label, seed): metrics.json} of a study folder's cells that have one."""
    out = {}
    for path in sorted(study.glob("cells/*/seed_*/run/metrics.json")):
        label, seed = path.parts[-4], int(path.parts[-3].removeprefix("seed_"))
        out[(label, seed)] = json.loads(path.read_text(encoding="utf-8"))
    return out


def top_value(document: dict, dotted: str) -> float | None:
    """A top-level metric by a dotted path whose keys may hold dots themselves ("prediction.1.0.twin")."""
    head, _, rest = dotted.partition(".")
    node = document.get(head)
    if head == "prediction" and isinstance(node, dict):
        horizon, _, predictor = rest.rpartition(".")
        node = (node.get(horizon) or {}).get(predictor)
        return float(node) if isinstance(node, int | float) else None
    return metric_value(node, rest) if isinstance(node, dict) else None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("old", type=Path, help="the reference study folder")
    parser.add_argument("new", type=Path, help="the study folder compared with it")
    parser.add_argument("--methods", default="gps_vo_imu_twin,gps_vo_imu,vo_imu", help="methods to compare")
    parser.add_argument("--metrics", default=",".join(DEFAULT_METRICS),
                        help=f"per-method metrics (any of {', '.join(METRICS)})")
    args = parser.parse_args()
    old, new = finished_runs(args.old), finished_runs(args.new)
    common = sorted(set(old) & set(new))
    if not common:
        print(f"no scenario and seed finished in both {args.old} and {args.new}", file=sys.stderr)
        return 2
    print(f"{len(common)} cells in both; only in the old: {len(set(old) - set(new))}, only in the new: "
          f"{len(set(new) - set(old))}")
    print("| scenario | method | metric | n | old mean | new mean | new / old (median) | 95 % CI | Wilcoxon p |")
    print("|---|---|---|---|---|---|---|---|---|")
    rows = [(m, k) for m in args.methods.split(",") for k in args.metrics.split(",")] + [("", k) for k in TOP_LEVEL]
    for label in sorted({lab for lab, _ in common}):
        seeds = [s for lab, s in common if lab == label]
        for method, metric in rows:
            def value(doc: dict, method=method, metric=metric) -> float | None:
                if not method:
                    return top_value(doc, metric)
                return metric_value((doc.get("methods") or {}).get(method) or {}, metric)

            a = [value(old[(label, s)]) for s in seeds]
            b = [value(new[(label, s)]) for s in seeds]
            if all(v is None for v in a) or all(v is None for v in b):
                continue
            p = paired(seeds, b, seeds, a)
            mean_a = np.nanmean([np.nan if v is None else v for v in a])
            mean_b = np.nanmean([np.nan if v is None else v for v in b])
            lo, hi = p["ci95"]
            print(f"| {label} | {method or '—'} | {metric} | {p['n']} | {mean_a:.3f} | {mean_b:.3f} | "
                  f"{p['median_ratio']:.2f} | [{lo:.2f}, {hi:.2f}] | {p['wilcoxon_p']:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
