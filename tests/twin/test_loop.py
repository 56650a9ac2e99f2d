"""TwinLoop: what the twin is re-synchronised to (`TwinEkfOptions.twin_resync`)."""

from __future__ import annotations

import numpy as np
import pytest

from skytwin.core.measurements import PoseEstimate
from skytwin.core.twin_ekf_options import TwinEkfOptions
from skytwin.fusion.twin_ekf import TwinEkf
from skytwin.twin.loop import TwinLoop, carried, with_height_of
from skytwin.twin_link.predictor import ConstantVelocityPredictor


class Seen(ConstantVelocityPredictor):
    """A constant-velocity twin that also keeps every estimate it was sent."""

    def __init__(self) -> None:
        super().__init__()
        self.sent: list[PoseEstimate] = []

    def update_estimate(self, estimate: PoseEstimate) -> None:
        self.sent.append(estimate)
        super().update_estimate(estimate)


def _z(t: float, east: float, up: float = 5.0) -> PoseEstimate:
    cov = np.diag([1.0, 1.0, 2.0, 1e-4, 1e-4, 1e-4])
    return PoseEstimate(t, np.array([east, 0.0, up]), np.array([1.0, 0.0, 0.0, 0.0]), cov, np.array([1.0, 0, 0]))


@pytest.mark.parametrize("resync", ["measurement", "filter"])
def test_the_twin_gets_the_measurement_or_the_filters_own_state(resync: str) -> None:
    twin = Seen()
    loop = TwinLoop({"twin": twin}, TwinEkf(TwinEkfOptions(twin_resync=resync)))
    outputs = [loop.step(_z(0.1 * k, 0.1 * k + (3.0 if k == 2 else 0.0))).output for k in range(1, 4)]
    assert len(twin.sent) == 3 and twin.sent[0].position_world.tolist() == [0.1, 0.0, 5.0]  # nothing to carry yet
    if resync == "measurement":
        assert [s.position_world[0] for s in twin.sent] == pytest.approx([0.1, 3.2, 0.3])
    else:  # the filter's previous output carried to the step's time at its own velocity, unflagged
        for k in (1, 2):
            expected = carried(outputs[k - 1], twin.sent[k].t)
            assert twin.sent[k].t == pytest.approx(0.1 * (k + 1))
            assert np.allclose(twin.sent[k].position_world, expected.position_world)
            assert np.array_equal(twin.sent[k].covariance, outputs[k - 1].covariance)
        assert abs(twin.sent[2].position_world[0] - 3.2) > 1.0  # the filter's blend, not the 3.2-m measurement


def test_carried_moves_at_the_estimates_velocity() -> None:
    moved = carried(_z(1.0, 2.0), 1.5)
    assert moved.t == 1.5 and moved.position_world.tolist() == [2.5, 0.0, 5.0] and moved.status == "ok"


def test_the_twin_gets_the_measurements_horizontal_state_at_the_filters_height() -> None:
    twin = Seen()
    loop = TwinLoop({"twin": twin}, TwinEkf(TwinEkfOptions(twin_resync="measurement_filter_height")))
    # the estimate's height jumps 2 m at the second step: the twin is sent the filter's height, not the jump
    outputs = [loop.step(_z(0.1 * k, 0.1 * k, 5.0 + (2.0 if k >= 2 else 0.0))).output for k in range(1, 4)]
    assert twin.sent[0].position_world.tolist() == [0.1, 0.0, 5.0]
    for k in (1, 2):
        expected = carried(outputs[k - 1], twin.sent[k].t)
        assert twin.sent[k].position_world[:2] == pytest.approx([0.1 * (k + 1), 0.0])  # the measurement's
        assert twin.sent[k].position_world[2] == pytest.approx(expected.position_world[2])  # the filter's
        assert twin.sent[k].velocity_world[2] == pytest.approx(expected.velocity_world[2])
        assert np.array_equal(twin.sent[k].covariance, _z(0, 0).covariance)
    assert abs(twin.sent[1].position_world[2] - 7.0) > 0.5


def test_with_height_of_keeps_everything_else() -> None:
    moved = with_height_of(_z(1.0, 2.0, 5.0), _z(1.0, -9.0, 3.0))
    assert moved.position_world.tolist() == [2.0, 0.0, 3.0] and moved.t == 1.0 and moved.status == "ok"
