"""Scoring a wind estimate against the truth (evaluation only): horizontal RMSE of window means.

Both series are averaged over consecutive windows [a, a + window) from `after_s` on, each window complete
inside both series, and the error of the mean horizontal wind (east, north) is scored: RMSE = √(mean |e|²)
[m/s] over the windows. Given the times the vehicle was in flight (`in_flight`, from the truth), only the
windows flown throughout count: on the ground the drag the estimate reads is gone, so the landing's last
seconds, like the take-off's first ones, are not a wind estimate to score. Averaging first scores the
estimate the way a user reads it (the mean wind over a few seconds), not its per-sample gust noise. Pure numpy.
"""

from __future__ import annotations

import numpy as np

AFTER_S = 30.0  #: skip the take-off and the filter's convergence [s]
WINDOW_S = 10.0  #: averaging window [s]


def window_means(t: np.ndarray, values: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Mean of `values` (N×k) over each window [edges[i], edges[i+1]) (M×k); NaN rows where a window is empty."""
    t, values = np.asarray(t, dtype=float), np.asarray(values, dtype=float)
    index = np.searchsorted(edges, t, side="right") - 1
    out = np.full((len(edges) - 1, values.shape[1]), np.nan)
    for i in range(len(edges) - 1):
        inside = index == i
        if inside.any():
            out[i] = values[inside].mean(axis=0)
    return out


def window_edges(t_end: float, after_s: float = AFTER_S, window_s: float = WINDOW_S) -> np.ndarray:
    """Edges after_s, after_s + window_s, … of the complete windows up to `t_end` [s] (empty if none fits)."""
    count = int(np.floor((t_end - after_s) / window_s + 1e-9)) if t_end > after_s else 0
    return after_s + window_s * np.arange(count + 1) if count > 0 else np.zeros(0)


def scored_windows(t_est: np.ndarray, wind_est: np.ndarray, t_true: np.ndarray, wind_true: np.ndarray,
                   after_s: float = AFTER_S, window_s: float = WINDOW_S,
                   in_flight=None) -> tuple[np.ndarray, np.ndarray]:
    """(window edges, flags of the windows scored): complete in both series and, given `in_flight` (t [s],
    airborne flags of the truth), flown throughout. Empty arrays where no window fits."""
    if len(t_est) == 0 or len(t_true) == 0:
        return np.zeros(0), np.zeros(0, dtype=bool)
    edges = window_edges(min(float(t_est[-1]), float(t_true[-1])), after_s, window_s)
    if len(edges) < 2:
        return np.zeros(0), np.zeros(0, dtype=bool)
    est = window_means(t_est, np.asarray(wind_est)[:, :2], edges)
    true = window_means(t_true, np.asarray(wind_true)[:, :2], edges)
    ok = np.isfinite(est).all(axis=1) & np.isfinite(true).all(axis=1)
    if in_flight is not None:
        t_flight, airborne = (np.asarray(a) for a in in_flight)
        grounded = window_means(t_flight, (~airborne.astype(bool)).astype(float)[:, None], edges)[:, 0]
        ok &= grounded == 0.0
    return edges, ok


def wind_rmse_h(t_est: np.ndarray, wind_est: np.ndarray, t_true: np.ndarray, wind_true: np.ndarray,
                after_s: float = AFTER_S, window_s: float = WINDOW_S, in_flight=None) -> dict:
    """metrics.json `wind`: {"rmse_h_10s_m_s": RMSE [m/s] or None, "n_windows": windows scored}. `in_flight`:
    (t [s], airborne flags) of the truth, or None to score every window."""
    edges, ok = scored_windows(t_est, wind_est, t_true, wind_true, after_s, window_s, in_flight)
    if not ok.any():
        return {"rmse_h_10s_m_s": None, "n_windows": 0}
    est = window_means(t_est, np.asarray(wind_est)[:, :2], edges)
    true = window_means(t_true, np.asarray(wind_true)[:, :2], edges)
    err = est[ok] - true[ok]
    return {"rmse_h_10s_m_s": round(float(np.sqrt(np.mean(np.sum(err ** 2, axis=1)))), 4), "n_windows": int(ok.sum())}


def scored_spans(edges: np.ndarray, ok: np.ndarray) -> list[tuple[float, float]]:
    """The scored windows merged into contiguous (start, end) spans [s], for a figure."""
    spans: list[tuple[float, float]] = []
    for i in np.nonzero(ok)[0]:
        a, b = float(edges[i]), float(edges[i + 1])
        if spans and abs(spans[-1][1] - a) < 1e-9:
            spans[-1] = (spans[-1][0], b)
        else:
            spans.append((a, b))
    return spans
