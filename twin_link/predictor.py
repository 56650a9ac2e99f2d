"""The twin's prediction interface, and the constant-velocity predictor used by the link's tests.

The dynamics twin (`skytwin.twin`: in this process, or in another one over the link) implements
`Predictor` and plugs into `TwinServer` and the twin loop unchanged. All inputs are skytwin types in
world ENU / body FLU, times on the twin's clock [s].
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from skytwin.core.measurements import ImuSample, PoseEstimate, Setpoint, WindEstimate


class Predictor(ABC):
    """Predicts the vehicle's pose from what has come over the link so far."""

    #: the state the predictor was last re-synchronised to (`skytwin.twin.predictor.TwinBase`), if it keeps one
    base = None
    #: whether `predict(t)` answers without an estimate at `t` (a twin over the link answers estimates only)
    predicts_unprompted = True

    def exchange(self, estimate: PoseEstimate) -> PoseEstimate | None:
        """The prediction for the estimate's time from the inputs before it, then the estimate taken in
        (`TwinServer`'s order)."""
        prediction = self.predict(estimate.t)
        self.update_estimate(estimate)
        return prediction

    def finish(self) -> None:  # noqa: B027 - optional
        """The end of the flight (a remote twin closes its link); nothing by default."""

    def link_summary(self) -> dict:
        """What the predictor's link carried ({} for a predictor in this process)."""
        return {}

    @abstractmethod
    def predict(self, t: float) -> PoseEstimate | None:
        """The predicted pose at `t` [s] from inputs before it, with covariance; None if it cannot yet."""

    @abstractmethod
    def update_estimate(self, estimate: PoseEstimate) -> None:
        """The vehicle's own estimate (from ODOMETRY)."""

    def update_setpoint(self, setpoint: Setpoint) -> None:  # noqa: B027 - optional input
        """What the vehicle is asked to fly (from POSITION_TARGET_LOCAL_NED); ignored by default."""

    def update_imu(self, imu: ImuSample) -> None:  # noqa: B027 - optional input
        """The vehicle's IMU (from HIGHRES_IMU); ignored by default."""

    def update_wind(self, wind: WindEstimate) -> None:  # noqa: B027 - optional input
        """The vehicle's wind estimate (WIND_COV); ignored by default: a twin flies in still air (the MuJoCo twin
        flies in it only with `fly_in_wind`), and only passes it on when it is over a link
        (`skytwin.twin.remote.RemoteTwin`)."""


class ConstantVelocityPredictor(Predictor):
    """p(t) = p_k + v_k·(t − t_k), attitude held; covariance grows by `accel_sigma` [m/s²] white acceleration.

    v_k is the estimate's own velocity, or the backward difference of the last two positions. Position
    variance adds ¼·σ_a²·Δt⁴ per axis and attitude variance `gyro_sigma`²·Δt [rad²].
    """

    def __init__(self, accel_sigma: float = 1.0, gyro_sigma: float = 0.05) -> None:
        self.accel_sigma = accel_sigma
        self.gyro_sigma = gyro_sigma
        self.last: PoseEstimate | None = None
        self.velocity = np.zeros(3)

    def update_estimate(self, estimate: PoseEstimate) -> None:
        if self.last is not None and estimate.t <= self.last.t:
            return  # late or duplicated: keep time order
        if estimate.velocity_world is not None and np.isfinite(estimate.velocity_world).all():
            self.velocity = np.asarray(estimate.velocity_world, dtype=float)
        elif self.last is not None:
            self.velocity = (estimate.position_world - self.last.position_world) / (estimate.t - self.last.t)
        self.last = estimate

    def predict(self, t: float) -> PoseEstimate | None:
        last = self.last
        if last is None:
            return None
        dt = max(0.0, t - last.t)
        base = last.covariance if np.isfinite(last.covariance).all() else np.diag([0.01] * 3 + [1e-4] * 3)
        cov = np.array(base, dtype=float)
        cov[:3, :3] += np.eye(3) * 0.25 * self.accel_sigma**2 * dt**4
        cov[3:, 3:] += np.eye(3) * self.gyro_sigma**2 * dt
        return PoseEstimate(t=t, position_world=last.position_world + self.velocity * dt, quat_wxyz=last.quat_wxyz,
                            covariance=cov, velocity_world=self.velocity.copy(), status="predicted")
