"""Pluggable state input of the controller: truth, or a stream of estimates.

- `TruthSource(sim)`: the simulator's truth (plain dataset generation).
- `EstimateSource(rate_source)`: the latest `PoseEstimate` pushed with `push(estimate)` (e.g. the fused
  VIO/GPS/twin estimate, as in the paper), extrapolated to the controller's time with its velocity and
  the body rate. The rate loop runs on the gyro, as a real autopilot's does: `rate_source()` returns the
  body rate [rad/s, FLU], typically the latest IMU gyro sample. If an estimate carries no velocity,
  it is differenced from the last two estimates.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
from scipy.spatial.transform import Rotation

from skytwin.core.errors import VehicleError
from skytwin.core.frames import quat_wxyz_to_rotation
from skytwin.core.measurements import PoseEstimate
from skytwin.vehicle.state import ControlState


class StateSource(Protocol):
    def control_state(self, t: float) -> ControlState:
        """The state the controller should act on at time `t` [s]."""
        ...


class TruthSource:
    """The simulator's truth."""

    def __init__(self, sim) -> None:
        self.sim = sim

    def control_state(self, t: float) -> ControlState:
        return self.sim.control_state()


class EstimateSource:
    """The latest pose estimate, extrapolated; `max_age_s`: older estimates raise VehicleError."""

    def __init__(self, rate_source: Callable[[], np.ndarray], max_age_s: float = 1.0) -> None:
        self.rate_source = rate_source
        self.max_age_s = float(max_age_s)
        self._latest: PoseEstimate | None = None
        self._previous: PoseEstimate | None = None
        self._R: Rotation | None = None
        self._velocity = np.zeros(3)

    def push(self, estimate: PoseEstimate) -> None:
        """Hand over a new estimate (times must increase)."""
        if self._latest is not None and estimate.t < self._latest.t:
            raise VehicleError(f"estimate at t={estimate.t} s is older than the previous one (t={self._latest.t} s)")
        if not (np.isfinite(estimate.position_world).all() and np.isfinite(estimate.quat_wxyz).all()):
            raise VehicleError(f"estimate at t={estimate.t} s is not finite: {estimate.position_world.tolist()}")
        self._previous, self._latest = self._latest, estimate
        self._R = quat_wxyz_to_rotation(estimate.quat_wxyz)
        if estimate.velocity_world is not None:
            self._velocity = np.array(estimate.velocity_world, dtype=float)
        elif self._previous is not None and estimate.t > self._previous.t:
            self._velocity = (estimate.position_world - self._previous.position_world) / (
                estimate.t - self._previous.t
            )

    @property
    def latest(self) -> PoseEstimate | None:
        return self._latest

    @property
    def ready(self) -> bool:
        """False until the first estimate: `FlightDriver` keeps the motors off (the vehicle waits, disarmed,
        as an autopilot does until its estimator has initialised)."""
        return self._latest is not None

    def control_state(self, t: float) -> ControlState:
        e = self._latest
        if e is None:
            raise VehicleError(f"controller at t={t:.4f} s: no pose estimate received yet")
        age = t - e.t
        if age > self.max_age_s:
            raise VehicleError(
                f"controller at t={t:.4f} s: latest pose estimate is {age:.3f} s old (> {self.max_age_s} s)"
            )
        w = np.array(self.rate_source(), dtype=float)
        age = max(age, 0.0)
        R = (self._R * Rotation.from_rotvec(w * age)).as_matrix() if age > 0 else self._R.as_matrix()
        return ControlState(t, e.position_world + self._velocity * age, self._velocity.copy(), R, w)
