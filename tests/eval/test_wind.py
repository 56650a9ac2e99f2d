"""Wind scoring (`skytwin.eval.wind`): horizontal RMSE of 10-s window means after 30 s."""

from __future__ import annotations

import numpy as np
import pytest

from skytwin.eval.wind import scored_spans, scored_windows, wind_rmse_h, window_edges


def test_a_constant_offset_is_scored_exactly_over_the_complete_windows() -> None:
    t_true = np.arange(0.0, 65.0, 0.01)
    truth = np.column_stack([np.sin(t_true), np.cos(t_true), 0.3 * np.ones_like(t_true)])
    t_est = np.arange(0.0, 65.0, 0.1)
    est = np.column_stack([np.sin(t_est) + 0.3, np.cos(t_est) - 0.4, np.zeros_like(t_est)])
    got = wind_rmse_h(t_est, est, t_true, truth)
    assert got["n_windows"] == 3  # [30, 40), [40, 50), [50, 60); [60, 70) is not complete
    assert got["rmse_h_10s_m_s"] == pytest.approx(0.5, abs=0.01)  # |(0.3, −0.4)|; the vertical is not scored


def test_gust_noise_averages_out_and_short_flights_score_nothing() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 80.0, 0.1)
    truth = np.tile([2.0, -1.0, 0.0], (len(t), 1))
    est = truth + rng.normal(0.0, 0.5, truth.shape)
    assert wind_rmse_h(t, est, t, truth)["rmse_h_10s_m_s"] < 0.15  # 0.5 m/s per sample, 100 per window
    assert wind_rmse_h(t[:250], est[:250], t, truth) == {"rmse_h_10s_m_s": None, "n_windows": 0}
    assert len(window_edges(29.0)) == 0 and list(window_edges(50.0)) == [30.0, 40.0, 50.0]


def test_only_the_windows_flown_throughout_are_scored() -> None:
    t = np.arange(0.0, 80.0, 0.1)
    truth = np.tile([2.0, -1.0, 0.0], (len(t), 1))
    est = truth.copy()
    est[t >= 65.0] = 0.0  # landed at 65 s: the estimate no longer reads the wind
    airborne = t < 65.0
    assert wind_rmse_h(t, est, t, truth)["n_windows"] == 4  # [30, 40) … [60, 70)
    assert wind_rmse_h(t, est, t, truth, in_flight=(t, airborne)) == {"rmse_h_10s_m_s": 0.0, "n_windows": 3}


def test_the_scored_windows_merge_into_the_spans_a_figure_shades() -> None:
    t = np.arange(0.0, 100.0, 0.1)
    truth = np.tile([2.0, -1.0, 0.0], (len(t), 1))
    airborne = (t < 52.0) | (t >= 60.0) & (t < 85.0)  # a touch-and-go at 52-60 s, landed at 85 s
    edges, ok = scored_windows(t, truth, t, truth, in_flight=(t, airborne))
    assert list(ok) == [True, True, False, True, True, False]  # [30, 40) … [80, 90); [90, 100) is incomplete
    assert scored_spans(edges, ok) == [(30.0, 50.0), (60.0, 80.0)]
    assert scored_spans(*scored_windows(t[:250], truth[:250], t, truth)) == []
