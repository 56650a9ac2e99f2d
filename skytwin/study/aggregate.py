"""Aggregates over a study's finished cells, read from each cell's run/metrics.json.

    aggregates[label][method][metric] = summarize(...)        # skytwin.study.stats
    paired[label]["A/B"][metric]      = paired(...)

Metrics are the per-method ones of `skytwin eval` (nested ones flattened with a dot, e.g.
`fault_windows.max_m`). Only finished cells count; cells are read in seed order, so the numbers do not
depend on which executor ran the cells or when they finished.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skytwin.core.errors import StudyError
from skytwin.study.stats import paired, summarize

METRICS = ("ate_m", "ate_aligned_m", "rpe_1m", "rpe_10m", "nees_mean", "nees_outside_faults_mean",
           "fault_windows.max_m",
           "fault_windows.rmse_m", "outside_faults_rmse_m", "after_faults_rmse_m", "camera_fault_windows.max_m",
           "camera_fault_windows.rmse_m", "lifecycle.alarms",
           "lifecycle.hold_s_max", "lifecycle.accepted_after_max_s")
NEES_DOF = 3.0  # position NEES of a consistent estimator averages its 3 degrees of freedom
PAIRS = (("gps_vo_imu_twin", "gps_vo_imu"), ("gps_vo_imu_twin", "gps_vo_imu_naive"))


@dataclass(frozen=True)
class FinishedCell:
    """A finished cell: its scenario label, seed and folder (holding run/)."""

    label: str
    seed: int
    folder: Path

    @property
    def run(self) -> Path:
        return self.folder / "run"


def metric_value(method_metrics: dict[str, Any], metric: str) -> float | None:
    """A (possibly dotted) metric of one method's metrics.json entry; None when absent or null."""
    node: Any = method_metrics
    for key in metric.split("."):
        if not isinstance(node, dict) or node.get(key) is None:
            return None
        node = node[key]
    return float(node) if isinstance(node, int | float) else None


def read_methods(cell: FinishedCell) -> dict[str, dict[str, Any]]:
    """The `methods` section of a cell's metrics.json; StudyError when it is unreadable."""
    path = cell.run / "metrics.json"
    try:
        methods = json.loads(path.read_text(encoding="utf-8"))["methods"]
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise StudyError(f"{path}: cannot read the metrics ({error})") from None
    if not isinstance(methods, dict):
        raise StudyError(f"{path}: 'methods' is not a mapping")
    return methods


def _table(cells: list[FinishedCell]) -> dict[str, dict[str, list[tuple[int, float | None]]]]:
    """method → metric → [(seed, value)], seeds ascending."""
    table: dict[str, dict[str, list[tuple[int, float | None]]]] = {}
    for cell in sorted(cells, key=lambda c: c.seed):
        for method, metrics in read_methods(cell).items():
            per = table.setdefault(method, {m: [] for m in METRICS})
            failed = bool(metrics.get("failed"))  # failed in flight: its partial scores are not comparable
            for metric in METRICS:
                per[metric].append((cell.seed, None if failed else metric_value(metrics, metric)))
    return table


def aggregate(cells: Iterable[FinishedCell]) -> tuple[dict, dict]:
    """(aggregates, paired) over finished cells, grouped by scenario label (labels and methods sorted)."""
    by_label: dict[str, list[FinishedCell]] = {}
    for cell in cells:
        by_label.setdefault(cell.label, []).append(cell)
    aggregates: dict[str, Any] = {}
    pairs: dict[str, Any] = {}
    for label in sorted(by_label):
        table = _table(by_label[label])
        aggregates[label] = {
            method: {metric: summarize([s for s, _ in rows], [v for _, v in rows],
                                       worst="ratio" if metric.startswith("nees_") else "max", target=NEES_DOF)
                     for metric, rows in table[method].items()}
            for method in sorted(table)}
        pairs[label] = {}
        for a, b in PAIRS:
            if a in table and b in table:
                pairs[label][f"{a}/{b}"] = {
                    metric: paired([s for s, _ in table[a][metric]], [v for _, v in table[a][metric]],
                                   [s for s, _ in table[b][metric]], [v for _, v in table[b][metric]])
                    for metric in METRICS}
    return aggregates, pairs
