"""The nominal twin's open-loop forward run: it holds a hover and follows a moving setpoint."""

from __future__ import annotations

import numpy as np

from skytwin.core.measurements import PoseEstimate, Setpoint
from skytwin.twin.forward import twin_displacements

COV = np.diag([0.01, 0.01, 0.01, 1e-4, 1e-4, 1e-4])


def test_a_hover_state_at_a_hover_setpoint_stays_put() -> None:
    hover = np.array([2.0, -1.0, 5.0])
    start = PoseEstimate(10.0, hover, np.array([1.0, 0.0, 0.0, 0.0]), COV, np.zeros(3))
    d = twin_displacements(start, lambda t: Setpoint(t, hover, np.zeros(3), 0.0), (0.1, 1.0, 3.0))
    assert d.shape == (3, 3) and np.isfinite(d).all()
    assert np.linalg.norm(d, axis=1).max() < 0.05, d


def test_a_cruise_state_on_a_moving_setpoint_moves_with_it() -> None:
    """Started on a setpoint cruising east at 2 m/s with that velocity, the twin covers ≈ 2 m/s · h; a twin
    that ignored its start velocity or its setpoints would not."""
    v = np.array([2.0, 0.0, 0.0])
    p0 = np.array([0.0, 0.0, 5.0])
    start = PoseEstimate(10.0, p0, np.array([1.0, 0.0, 0.0, 0.0]), COV, v)
    sp = lambda t: Setpoint(t, p0 + v * (t - 10.0), v, 0.0)  # noqa: E731
    d = twin_displacements(start, sp, (1.0, 3.0))
    np.testing.assert_allclose(d, np.outer([1.0, 3.0], v), atol=0.1)


def test_a_start_inside_the_ground_is_scored_from_the_ground() -> None:
    """An estimate 2.5 m below the ground (a landed vehicle whose height estimate drifted): the twin starts on
    its ground plane, and the displacement is measured from there, not from inside the ground (which would
    score the clamp itself as 2.5 m of predicted motion)."""
    pad = np.array([1.0, 1.0, 0.0])
    start = PoseEstimate(10.0, pad - [0.0, 0.0, 2.5], np.array([1.0, 0.0, 0.0, 0.0]), COV, np.zeros(3))
    d = twin_displacements(start, lambda t: Setpoint(t, pad, np.zeros(3), 0.0), (0.1, 1.0))
    assert np.linalg.norm(d, axis=1).max() < 0.3, d


def test_a_reused_simulator_predicts_exactly_as_a_new_one() -> None:
    """`prediction_scores` hands every forward run one simulator; each run resets it, so after a cruise, a
    start in the ground and another cruise the displacements are a new simulator's, bit for bit."""
    from skytwin.twin.predictor import still_air_sim
    from skytwin.vehicle.params import load_nominal_params

    params = load_nominal_params()
    sim = still_air_sim(params)
    v = np.array([2.0, 0.0, 0.0])
    p0 = np.array([0.0, 0.0, 5.0])
    sp = lambda t: Setpoint(t, p0 + v * (t - 10.0), v, 0.0)  # noqa: E731
    q = np.array([1.0, 0.0, 0.0, 0.0])
    starts = [PoseEstimate(10.0, p0, q, COV, v), PoseEstimate(11.0, np.array([1.0, 1.0, -2.5]), q, COV, np.zeros(3)),
              PoseEstimate(12.0, p0 + 2.0 * v, q, COV, v)]
    for start in starts:
        fresh = twin_displacements(start, sp, (0.1, 1.0, 3.0), params=params)
        reused = twin_displacements(start, sp, (0.1, 1.0, 3.0), params=params, sim=sim)
        assert fresh.tobytes() == reused.tobytes()
