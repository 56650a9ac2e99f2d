"""Predictors scored on displacement: RMS of the 3-D error of p̂(t+h) − p(t) against the true p(t+h) − p(t).

Scoring absolute predicted positions against truth only measures the bias of the estimate the vehicle
flies on (every predictor starts from it); the displacement over a horizon h removes that common offset and
leaves what each predictor knows about the motion. Pure functions of arrays; world ENU, metres, seconds.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

HORIZONS_S = (0.1, 1.0, 3.0)  #: scored horizons [s]
PREDICTORS = ("twin", "setpoint", "constant_velocity")


def horizon_key(h: float) -> str:
    """metrics.json's key for a horizon: "0.1", "1.0", "3.0"."""
    return f"{float(h):.1f}"


def true_displacements(t_truth: np.ndarray, p_truth: np.ndarray, t: np.ndarray, h: float) -> np.ndarray:
    """p(t+h) − p(t) [m] (N×3) from the truth samples (t_truth ascending, p_truth N×3), linearly interpolated;
    NaN where t+h is past the last truth sample."""
    t_truth = np.asarray(t_truth, dtype=float)
    p_truth = np.asarray(p_truth, dtype=float)
    t = np.asarray(t, dtype=float)

    def at(tq: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(tq, t_truth, p_truth[:, i]) for i in range(3)], axis=1)

    out = at(t + h) - at(t)
    out[(t + h > t_truth[-1] + 1e-9) | (t < t_truth[0] - 1e-9)] = np.nan
    return out


def rms_error(predicted: np.ndarray, true: np.ndarray) -> float:
    """RMS of the 3-D error norm [m] over rows where both are finite (NaN if none)."""
    err = np.asarray(predicted, dtype=float) - np.asarray(true, dtype=float)
    ok = np.isfinite(err).all(axis=1)
    if not ok.any():
        return float("nan")
    return float(np.sqrt(np.mean(np.sum(err[ok] ** 2, axis=1))))


def score_displacements(predicted: Mapping[str, np.ndarray], true: np.ndarray) -> dict[str, float]:
    """{predictor: RMS [m]} of each predictor's displacements (N×3, rows matching `true`)."""
    return {name: rms_error(d, true) for name, d in predicted.items()}
