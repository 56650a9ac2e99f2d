"""The ground twin's endpoint: receives the vehicle's stream and answers each estimate with a prediction.

For every vehicle ODOMETRY at vehicle time t_v the twin maps it onto its own clock with TIMESYNC
(t = t_v − offset), asks the predictor for the pose at t + horizon from what it knew *before* this
estimate, then feeds the estimate in. The answer is an ODOMETRY (LOCAL_NED / BODY_FRD, with pose
covariance) stamped back on the vehicle's clock; with nothing to predict from yet it still answers,
with quality −1, so a lock-step vehicle never waits forever. Setpoints and IMU go to the predictor too, and
so does the vehicle's wind estimate (WIND_COV, made on the vehicle side; the latest is in the summary).

Lock-step (`options.lockstep`): both ends run on simulation time, so the clocks are the same and the
twin makes no TIMESYNC requests of its own (it still answers them).
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import replace

import numpy as np

from skytwin.core.errors import LinkError
from skytwin.twin_link import codec
from skytwin.twin_link.endpoint import MavEndpoint, PeerId
from skytwin.twin_link.mav import mavlink
from skytwin.twin_link.options import TwinServerOptions
from skytwin.twin_link.predictor import Predictor
from skytwin.twin_link.timesync import Clock, MonotonicClock, SimClock, TimeSync
from skytwin.twin_link.wind_cov import wind_from_wind_cov

log = logging.getLogger(__name__)


def quality_from_covariance(cov: np.ndarray, sigma_at_quality_1_m: float = 2.0) -> int:
    """MAVLink quality 1..100 from the 1-σ position error (mean of the x/y/z variances); 0 if unknown."""
    cov = np.asarray(cov, dtype=float)
    if not np.isfinite(cov[:3, :3]).all():
        return 0
    sigma = float(np.sqrt(max(0.0, np.trace(cov[:3, :3]) / 3.0)))
    return int(np.clip(round(100.0 * (1.0 - sigma / sigma_at_quality_1_m)), 1, 100))


class TwinServer:
    """Twin side of the link; `serve()` runs until a stop event, a bound on messages, or a wall-time cap."""

    def __init__(self, options: TwinServerOptions, key: bytes | None, predictor: Predictor,
                 clock: Clock | None = None) -> None:
        self.options = options
        peers = [PeerId(options.vehicle_system_id, c) for c in options.vehicle_component_ids]
        self.endpoint = MavEndpoint(options.url, options.system_id, options.component_id, key, peers=peers,
                                    source="twin serve --listen")
        self.predictor = predictor
        self.clock = clock if clock is not None else (SimClock() if options.lockstep else MonotonicClock())
        self.timesync = TimeSync(self.clock)
        self.stats = {"estimates": 0, "predictions": 0, "no_prediction": 0, "setpoints": 0, "imu": 0,
                      "vehicle_heartbeats": 0, "bad_estimates": 0, "handler_errors": 0, "winds": 0}
        self.last_wind = None
        self._next_heartbeat = 0.0
        self._next_timesync = 0.0
        self.vehicle_seen = False

    def __enter__(self) -> TwinServer:
        self.endpoint.open()
        return self

    def __exit__(self, *exc) -> None:
        self.endpoint.close()

    def handle(self, msg) -> None:
        kind = msg.get_type()
        self.vehicle_seen = True
        if kind == "ODOMETRY":
            self._on_estimate(msg)
        elif kind == "TIMESYNC":
            if isinstance(self.clock, SimClock) and msg.tc1 == 0:
                self.clock.t = max(self.clock.t, msg.ts1 * 1e-9)  # lock-step: one simulation clock
            reply = self.timesync.handle(msg)
            if reply is not None:
                self.endpoint.send(reply)
        elif kind == "POSITION_TARGET_LOCAL_NED":
            self.stats["setpoints"] += 1
            sp = codec.setpoint_from_position_target(msg)
            self.predictor.update_setpoint(replace(sp, t=self.timesync.to_local_s(sp.t)))
        elif kind == "HIGHRES_IMU":
            self.stats["imu"] += 1
            imu = codec.imu_from_highres(msg)
            self.predictor.update_imu(replace(imu, t=self.timesync.to_local_s(imu.t)))
        elif kind == "WIND_COV":
            self.stats["winds"] += 1
            wind = wind_from_wind_cov(msg)
            self.last_wind = replace(wind, t=self.timesync.to_local_s(wind.t))
            self.predictor.update_wind(self.last_wind)
        elif kind == "HEARTBEAT":
            self.stats["vehicle_heartbeats"] += 1

    def _on_estimate(self, msg) -> None:
        try:
            est = codec.estimate_from_odometry(msg)
        except LinkError as error:
            self.stats["bad_estimates"] += 1
            log.warning("ignored a vehicle estimate: %s", error)
            return
        if isinstance(self.clock, SimClock):
            self.clock.t = max(self.clock.t, est.t)
        t_local = self.timesync.to_local_s(est.t)
        est = replace(est, t=t_local)
        self.stats["estimates"] += 1
        prediction = self.predictor.predict(t_local + self.options.horizon_s)
        self.predictor.update_estimate(est)
        answer_t = msg.time_usec * 1e-6 + self.options.horizon_s  # on the vehicle's clock
        if prediction is None:
            self.stats["no_prediction"] += 1
            reply = mavlink.MAVLink_odometry_message(
                time_usec=codec.t_to_usec(answer_t), frame_id=mavlink.MAV_FRAME_LOCAL_NED,
                child_frame_id=mavlink.MAV_FRAME_BODY_FRD, x=0.0, y=0.0, z=0.0, q=[1.0, 0.0, 0.0, 0.0],
                vx=codec.NAN, vy=codec.NAN, vz=codec.NAN, rollspeed=codec.NAN, pitchspeed=codec.NAN,
                yawspeed=codec.NAN, pose_covariance=[codec.NAN] + [0.0] * 20,
                velocity_covariance=[codec.NAN] + [0.0] * 20, reset_counter=0,
                estimator_type=mavlink.MAV_ESTIMATOR_TYPE_UNKNOWN, quality=-1)
        else:
            reply = codec.odometry(replace(prediction, t=answer_t), estimator_type=mavlink.MAV_ESTIMATOR_TYPE_UNKNOWN,
                                   quality=quality_from_covariance(prediction.covariance),
                                   reset_counter=getattr(self.predictor, "reset_counter", 0))  # re-syncs
            self.stats["predictions"] += 1
        self.endpoint.send(reply)

    def service(self) -> None:
        """HEARTBEAT, and TIMESYNC requests unless lock-step, on the wall clock, once the vehicle is heard."""
        if not self.vehicle_seen:
            return
        now = time.monotonic()
        if now >= self._next_heartbeat:
            self.endpoint.send(codec.heartbeat(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID))
            self._next_heartbeat = now + self.options.heartbeat_period_s
        if not self.options.lockstep and now >= self._next_timesync:
            self.endpoint.send(self.timesync.request())
            self._next_timesync = now + self.options.timesync_period_s

    def step(self, timeout_s: float = 0.05) -> int:
        msgs = self.endpoint.poll(timeout_s)
        for msg in msgs:
            try:
                self.handle(msg)
            except Exception as error:  # noqa: BLE001 - one bad message must not stop the server
                self.stats["handler_errors"] += 1
                if self.stats["handler_errors"] <= 10:
                    log.warning("twin: %s from the vehicle could not be handled: %r", msg.get_type(), error)
        self.service()
        return len(msgs)

    def serve(self, stop: threading.Event | None = None, max_wall_s: float | None = None,
              idle_exit_s: float | None = None) -> dict:
        """Serve until `stop` is set, `max_wall_s` [s] passes, or no message for `idle_exit_s` [s]; returns stats."""
        start = last = time.monotonic()
        while stop is None or not stop.is_set():
            now = time.monotonic()
            if max_wall_s is not None and now - start > max_wall_s:
                break
            if idle_exit_s is not None and now - last > idle_exit_s:
                break
            if self.step(0.05):
                last = time.monotonic()
        return self.summary()

    def summary(self) -> dict:
        w = self.last_wind
        wind = None if w is None else {"t": round(w.t, 6), "wind_enu_m_s": [round(float(c), 4) for c in w.wind_world],
                                       "sigma_m_s": [round(float(s), 4) for s in np.sqrt(w.variance)]}
        return {"stats": dict(self.stats), "wind": wind, "counters": self.endpoint.counters.as_dict(),
                "timesync": {"offset_s": self.timesync.offset_s, "rtt_s": self.timesync.rtt_s,
                             "samples": len(self.timesync.samples)},
                "state": self.endpoint.state_size()}
