"""The twin in its own process (`skytwin twin serve --predictor mujoco --lockstep`) over the signed link, as a
`Predictor`: callers treat it exactly as the in-process twin."""

from __future__ import annotations

import numpy as np

from skytwin.core.errors import LinkError
from skytwin.core.measurements import ImuSample, PoseEstimate, Setpoint, WindEstimate
from skytwin.twin_link.predictor import Predictor


class RemoteTwin(Predictor):
    """Lock-step on simulation time: IMU samples and setpoints are sent as they happen; `exchange(estimate)`
    sends the estimate and waits for the twin's answer (its prediction for that time, made before the
    estimate). A twin over the link answers estimates only, so it never predicts unprompted.

    The twin's re-sync count comes back in ODOMETRY `reset_counter` (the answer to estimate k counts up to
    and including k), so `base` — the state the twin was re-synchronised to at the previous estimate, for the
    EKF's increments — is known without a side channel: with `resync_mode: hard` it is the estimate sent;
    with `kalman` (the default) it is `kalman_resync` of the twin's answer (its prediction and covariance,
    both on the link) towards the estimate sent. `options` must be the twin process's
    `TwinPredictorOptions` (`--twin-options`).

    `update_wind` passes the vehicle's wind estimate on as WIND_COV, at the height of the last estimate sent
    above `origin_altitude_m` [m] (the ENU origin's altitude); the twin shows it, and flies
    in it only with `fly_in_wind` (off by default).
    """

    predicts_unprompted = False

    def __init__(self, url: str, key: bytes | None, guard_s: float = 30.0, options=None,
                 origin_altitude_m: float | None = None) -> None:
        from skytwin.twin.predictor import TwinPredictorOptions
        from skytwin.twin_link.options import VehicleLinkOptions
        from skytwin.twin_link.vehicle import VehicleLink
        from skytwin.vehicle.params import load_nominal_params

        self.link = VehicleLink(VehicleLinkOptions(url=url, lockstep=True, lockstep_guard_s=guard_s), key)
        self.link.endpoint.open()
        self.options = options or TwinPredictorOptions()
        self.floor_m = load_nominal_params().body.box_size_m[2] / 2.0  # the twin's ground clearance
        self.base = None
        self._last_counter: int | None = None
        self._counters: dict | None = None
        self.stats: dict = {"exchanges": 0}
        self.origin_altitude_m = origin_altitude_m
        self._last_up_m: float | None = None

    def update_imu(self, imu: ImuSample) -> None:
        self.link.send(imu)

    def update_setpoint(self, setpoint: Setpoint) -> None:
        self.link.send(setpoint)

    def predict(self, t: float) -> PoseEstimate | None:
        """Nothing: the twin over the link predicts only in answer to an estimate (`exchange`)."""
        return None

    def update_estimate(self, estimate: PoseEstimate) -> None:
        self.exchange(estimate)

    def exchange(self, estimate: PoseEstimate) -> PoseEstimate | None:
        from skytwin.twin_link import codec

        count = self.link.prediction_count
        self._last_up_m = float(estimate.position_world[2])
        self.link.send(estimate)
        self.link.await_answer(estimate.t)
        self.stats["exchanges"] += 1
        prediction = self.link.predictions[-1] if self.link.prediction_count > count else None
        counter = self.link.reset_counters.get(codec.t_to_usec(estimate.t), 0)
        resynced = self._last_counter is not None and counter != self._last_counter
        self._last_counter = counter
        if resynced or self.base is None:
            self._rebuild_base(estimate, prediction, counter)
        return prediction

    def update_wind(self, wind: WindEstimate) -> None:
        if self.origin_altitude_m is None or self._last_up_m is None:
            raise LinkError("RemoteTwin: a wind estimate needs the ENU origin's altitude and an estimate before it")
        self.link.send_wind(wind, self.origin_altitude_m + self._last_up_m)

    def _rebuild_base(self, estimate: PoseEstimate, prediction: PoseEstimate | None, counter: int) -> None:
        """The state the twin re-synced to at `estimate`, from what the link carried."""
        from skytwin.twin.predictor import TwinBase, kalman_resync

        v = estimate.velocity_world
        if self.options.resync_mode == "kalman" and self.base is not None and prediction is not None:
            p, q, v, _cov = kalman_resync(prediction.position_world, prediction.quat_wxyz,
                                          prediction.velocity_world, prediction.covariance, estimate,
                                          max(0.0, estimate.t - self.base.t), self.options)
        else:  # hard re-sync (and the first estimate, which initialises the twin): it took this estimate
            p, q = np.array(estimate.position_world, dtype=float), np.asarray(estimate.quat_wxyz)
            if v is None or not np.isfinite(v).all():
                v = prediction.velocity_world if prediction is not None else None
        if v is None:
            self.base = None  # the twin kept a velocity the link did not tell
            return
        p, v = np.array(p, dtype=float), np.array(v, dtype=float)
        if p[2] < self.floor_m:  # ... never inside the ground (MujocoTwinPredictor._above_ground)
            p[2], v[2] = self.floor_m, max(0.0, v[2])
        self.base = TwinBase(float(estimate.t), p, v, np.asarray(q, dtype=float), counter)

    def link_summary(self) -> dict:
        """What the link carried; with the endpoint's packet counters once `finish` has closed it."""
        lk = self.link
        out = {"predictions": lk.prediction_count, "no_prediction": lk.no_prediction,
               "sent_estimates": lk.sent_estimates, "sent_winds": lk.sent_winds, "signing": True}
        if self._counters is not None:
            out["counters"] = dict(self._counters)
        return out

    def finish(self) -> None:
        """The closing TIMESYNC barrier, then close the link."""
        self.link.barrier()
        self._counters = self.link.endpoint.counters.as_dict()
        self.stats.update(self._counters)
        self.link.endpoint.close()
