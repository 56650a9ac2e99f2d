"""The slow share of eph², learned from fix-to-fix changes against a dead reckoning."""

from __future__ import annotations

import numpy as np
import pytest

from skytwin.fusion.gps_error_split import SlowShareEstimator


def receiver_errors(white_share: float, n: int, tau_s: float, sigma_m: float, seed: int) -> np.ndarray:
    """n horizontal errors [m] at 1 Hz: a first-order Markov part and a white part, `white_share` of σ²."""
    rng = np.random.default_rng(seed)
    phi = np.exp(-1.0 / tau_s)
    slow = np.zeros((n, 2))
    slow[0] = rng.normal(0.0, 1.0, 2)
    for k in range(1, n):
        slow[k] = phi * slow[k - 1] + np.sqrt(1.0 - phi ** 2) * rng.normal(0.0, 1.0, 2)
    white = rng.normal(0.0, 1.0, (n, 2))
    return sigma_m * (np.sqrt(1.0 - white_share) * slow + np.sqrt(white_share) * white)


@pytest.mark.parametrize("white_share", [0.1, 0.5])
def test_the_share_is_recovered_from_the_changes(white_share):
    shares = []
    for seed in range(5):
        errors = receiver_errors(white_share, 200, 60.0, 2.0, seed)
        estimator = SlowShareEstimator(tau_s=60.0)
        for k in range(1, len(errors)):
            estimator.add(1.0, errors[k] - errors[k - 1], 2.0)
        shares.append(estimator.share())
    assert np.mean(shares) == pytest.approx(1.0 - white_share, abs=0.06)


def test_a_step_fault_does_not_move_it():
    errors = receiver_errors(0.1, 200, 60.0, 2.0, 7)
    clean, stepped = SlowShareEstimator(tau_s=60.0), SlowShareEstimator(tau_s=60.0)
    step = np.where(np.arange(200)[:, None] >= 100, [10.0, 0.0], [0.0, 0.0])
    for k in range(1, len(errors)):
        clean.add(1.0, errors[k] - errors[k - 1], 2.0)
        stepped.add(1.0, errors[k] + step[k] - errors[k - 1] - step[k - 1], 2.0)
    assert stepped.share() == pytest.approx(clean.share(), abs=0.02)


def test_no_estimate_until_enough_changes_and_clipped():
    estimator = SlowShareEstimator(tau_s=60.0, min_changes=30)
    for _ in range(29):
        estimator.add(1.0, np.zeros(2), 1.0)
    assert estimator.share() is None
    estimator.add(1.0, np.zeros(2), 1.0)
    assert estimator.share() == estimator.share_max  # no change at all: all of it slow, clipped
    estimator.add(0.0, np.ones(2), 1.0)  # no time between them, or no σ: not a change to learn from
    estimator.add(1.0, np.ones(2), 0.0)
    assert len(estimator.changes) == 30
