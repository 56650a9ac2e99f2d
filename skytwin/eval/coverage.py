"""How much of a trajectory, and of the truth, a score actually rests on.

An ATE over 40 % of a flight looks as good as one over all of it; these numbers say which it is.
`trajectory_coverage` = matched poses / poses in the file; `truth_coverage` = time span of the matched
poses / time span of the ground truth (both fractions in [0, 1]).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from skytwin.core.errors import EvalError

#: below this fraction of either coverage, `skytwin eval` fails unless --allow-partial
MIN_COVERAGE = 0.9


def coverage(t_traj: np.ndarray, t_matched: np.ndarray, t_truth: np.ndarray) -> dict[str, Any]:
    """{poses_matched, trajectory_coverage, truth_coverage} of one scored trajectory (times [s])."""
    matched = len(t_matched)
    span_truth = float(t_truth[-1] - t_truth[0]) if len(t_truth) > 1 else 0.0
    span_matched = float(t_matched[-1] - t_matched[0]) if matched > 1 else 0.0
    return {
        "poses_matched": int(matched),
        "trajectory_coverage": round(matched / len(t_traj), 4) if len(t_traj) else 0.0,
        "truth_coverage": round(min(1.0, span_matched / span_truth), 4) if span_truth > 0 else 0.0,
    }


def partial_methods(methods: dict[str, dict[str, Any]], minimum: float = MIN_COVERAGE) -> list[str]:
    """Names of the methods whose trajectory or truth coverage is below `minimum`."""
    return [name for name, m in methods.items()
            if m.get("trajectory_coverage", 1.0) < minimum or m.get("truth_coverage", 1.0) < minimum]


def require_coverage(path: str | Path, metrics: dict[str, Any], truth_source: str,
                     minimum: float = MIN_COVERAGE) -> None:
    """EvalError naming the trajectory file (and the truth file) if its coverage is below `minimum`."""
    traj, truth = metrics["trajectory_coverage"], metrics["truth_coverage"]
    if traj >= minimum and truth >= minimum:
        return
    raise EvalError(f"{path}: only {traj:.0%} of its poses match {truth_source} and they cover {truth:.0%} of "
                    f"the truth's time span (minimum {minimum:.0%}); pass --allow-partial to score it anyway")
