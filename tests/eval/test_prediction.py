"""Displacement scoring: known answers on synthetic truths."""

from __future__ import annotations

import numpy as np

from skytwin.eval.prediction import horizon_key, rms_error, score_displacements, true_displacements


def _constant_velocity_truth(v=(1.0, -0.5, 0.2), offset=(3.0, 4.0, 10.0)):
    t = np.arange(0.0, 30.0 + 1e-9, 0.1)
    return t, np.asarray(offset) + np.outer(t, v)


def test_constant_velocity_scores_zero_on_a_constant_velocity_truth() -> None:
    v = np.array([1.0, -0.5, 0.2])
    t_truth, p_truth = _constant_velocity_truth(v)
    t = np.arange(5.0, 27.0, 1.0)
    for h in (0.1, 1.0, 3.0):
        true = true_displacements(t_truth, p_truth, t, h)
        cv = np.tile(v * h, (len(t), 1))
        hover = np.zeros((len(t), 3))
        scores = score_displacements({"constant_velocity": cv, "hover": hover}, true)
        assert scores["constant_velocity"] < 1e-9
        assert abs(scores["hover"] - np.linalg.norm(v) * h) < 1e-9  # every error is |v|·h


def test_a_common_position_offset_does_not_change_the_score() -> None:
    """The whole point: the absolute bias of the estimate the predictors start from cancels."""
    t_truth, p_truth = _constant_velocity_truth()
    _, shifted = _constant_velocity_truth(offset=(50.0, -20.0, 0.0))
    t = np.arange(5.0, 20.0, 1.0)
    a = true_displacements(t_truth, p_truth, t, 1.0)
    b = true_displacements(t_truth, shifted, t, 1.0)
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_horizons_past_the_end_are_not_scored() -> None:
    t_truth, p_truth = _constant_velocity_truth()
    t = np.array([26.0, 27.5, 29.0])
    true = true_displacements(t_truth, p_truth, t, 3.0)
    assert np.isfinite(true[0]).all() and np.isnan(true[1:]).all()
    pred = np.zeros((3, 3))
    assert abs(rms_error(pred, true) - np.linalg.norm(true[0])) < 1e-12
    assert np.isnan(rms_error(pred[1:], true[1:]))


def test_rms_is_over_the_3d_norm() -> None:
    true = np.zeros((2, 3))
    pred = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]])
    assert abs(rms_error(pred, true) - np.sqrt(25.0 / 2.0)) < 1e-12


def test_horizon_keys() -> None:
    assert [horizon_key(h) for h in (0.1, 1, 3.0)] == ["0.1", "1.0", "3.0"]
