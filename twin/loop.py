"""One twin-EKF step per multi-sensor estimate, the same for every flight (closed loop, stand-in, replay).

Per estimate z at time t, in the link's order:
1. the estimate sent to the twin: with `twin_resync: measurement` the multi-sensor estimate, carrying a NaN
   covariance (the vehicle's fault flag, as MAVLink marks an unusable covariance) while the EKF holds a
   position fault, so a faulted fix never re-synchronises it; the first unflagged one after a hold
   re-synchronises it, and the EKF's record of that step says so. With `twin_resync: filter` the EKF's own
   last output carried to t (never flagged: during a hold it is the dead reckoning, which no fault touched).
   With `twin_resync: measurement_filter_height` the multi-sensor estimate as with `measurement`, but at the
   filter's carried height and vertical velocity (`with_height_of`);
2. every predictor predicts t from earlier inputs, then takes the sent estimate (`Predictor.exchange`);
3. the EKF's process input is the twin's prediction, differenced from the state the twin was re-synced to
   (`twin_step`), and the EKF fuses it with the measured estimate.
Without an estimate (its estimator failed in flight) the EKF carries on with the twin's own prediction.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from skytwin.core.measurements import PoseEstimate
from skytwin.twin_link.predictor import Predictor


def twin_step(prediction: PoseEstimate | None, base_before, previous: PoseEstimate | None):
    """The twin EKF's process input for one interval, or None without a prediction.

    `base_before` is the twin's re-sync state (`TwinBase`) before this estimate went in; it is the interval's
    start only if the twin was re-synced at the previous prediction's time, else the previous prediction is.
    """
    from skytwin.fusion.twin_ekf import TwinStep

    if prediction is None:
        return None
    base = None
    if base_before is not None and previous is not None and abs(base_before.t - previous.t) < 1e-9:
        base = PoseEstimate(base_before.t, base_before.position_world, base_before.quat_wxyz,
                            velocity_world=base_before.velocity_world)
    return TwinStep(prediction, base)


def flagged(estimate: PoseEstimate, t: float | None = None) -> PoseEstimate:
    """`estimate` with the fault flag: an unknown (NaN) covariance and status `twin_fault` (stamped `t`)."""
    return PoseEstimate(estimate.t if t is None else t, estimate.position_world, estimate.quat_wxyz,
                        np.full((6, 6), np.nan), estimate.velocity_world, status="twin_fault")


def carried(estimate: PoseEstimate, t: float) -> PoseEstimate:
    """`estimate` carried to `t` [s] at its own velocity (attitude and covariance as they were)."""
    velocity = estimate.velocity_world
    shift = np.zeros(3) if velocity is None else np.asarray(velocity, dtype=float) * (float(t) - estimate.t)
    return PoseEstimate(float(t), np.asarray(estimate.position_world, dtype=float) + shift, estimate.quat_wxyz,
                        estimate.covariance, velocity, status="ok")


def with_height_of(estimate: PoseEstimate, source: PoseEstimate) -> PoseEstimate:
    """`estimate` with the height [m, ENU up] and vertical velocity of `source` (same time; else as it was)."""
    position = np.array(estimate.position_world, dtype=float)
    position[2] = float(source.position_world[2])
    velocity = estimate.velocity_world
    if velocity is not None and source.velocity_world is not None:
        velocity = np.array(velocity, dtype=float)
        velocity[2] = float(source.velocity_world[2])
    return PoseEstimate(estimate.t, position, estimate.quat_wxyz, estimate.covariance, velocity,
                        status=estimate.status)


@dataclass
class TwinLoopStep:
    """One step's result: the EKF output (None without an EKF) and every predictor's prediction."""

    output: PoseEstimate | None
    predictions: dict[str, PoseEstimate | None] = field(default_factory=dict)


class TwinLoop:
    """The twin EKF on `predictors["twin"]`, with any other predictors (baselines) fed the same estimates.

    `ekf` may be None: the predictors are then only exchanged with (predictor studies without a filter).
    """

    def __init__(self, predictors: Mapping[str, Predictor], ekf=None, twin: str = "twin") -> None:
        self.predictors, self.ekf, self.twin_name = dict(predictors), ekf, twin
        self.fault = False
        self.held = False  #: the estimate sent at the previous step was flagged
        self.previous: PoseEstimate | None = None
        #: the filter's last output, which `twin_resync: filter` sends (carried to the step's time)
        self.last_output: PoseEstimate | None = None
        resync = getattr(ekf.options, "twin_resync", "measurement") if ekf is not None else "measurement"
        self.resync_to_filter = resync == "filter"
        self.height_from_filter = resync == "measurement_filter_height"

    @property
    def twin(self) -> Predictor | None:
        return self.predictors.get(self.twin_name)

    def step(self, z: PoseEstimate, measured: PoseEstimate | None = None, velocity_body=None,
             t: float | None = None, baro: tuple = ()) -> TwinLoopStep:
        """Fuse the estimate `z` (`measured` is what the EKF fuses, default `z`; `velocity_body` the VIO's
        body-frame velocity [m/s, FLU] for the EKF's velocity update; `t` the step's time when `z` is an
        older estimate carried forward, which stamps the flagged one; `baro` the barometer samples since the
        previous step)."""
        filtered = self.resync_to_filter and self.last_output is not None
        if filtered:  # the state the vehicle flies on, carried to t: never flagged
            sent = carried(self.last_output, z.t if t is None else t)
        else:
            sent = flagged(z, t) if self.fault else z
            if self.height_from_filter and self.last_output is not None and not self.fault:
                sent = with_height_of(sent, carried(self.last_output, sent.t))
        resync = self.held and not self.fault  # the first unflagged estimate after a hold re-syncs the twin
        self.held = self.fault and not filtered
        twin = self.twin
        base_before = twin.base if twin is not None else None
        predictions = {name: p.exchange(sent) for name, p in self.predictors.items()}
        if self.ekf is None:
            return TwinLoopStep(None, predictions)
        prediction = predictions.get(self.twin_name)
        out = self.ekf.step(measured if measured is not None else z,
                            twin_step(prediction, base_before, self.previous), velocity_body=velocity_body,
                            baro=baro)
        self.fault, self.previous, self.last_output = out.status == "position_fault", prediction, out
        if resync and self.ekf.records:
            record = self.ekf.records[-1]
            record.reason = "; ".join(r for r in (record.reason, "twin re-synced to the estimate") if r)
        return TwinLoopStep(out, predictions)

    def coast(self, t: float, baro: tuple = ()) -> TwinLoopStep:
        """No estimate at `t`: the EKF carries on with the twin's prediction alone (if the twin can make one
        without an estimate; a twin over the link answers only estimates)."""
        twin = self.twin
        prediction = twin.predict(t) if twin is not None and twin.predicts_unprompted else None
        out = self.ekf.step(None, twin_step(prediction, None, self.previous), t=t, baro=baro)
        self.previous, self.last_output = prediction, out
        return TwinLoopStep(out, {self.twin_name: prediction})
