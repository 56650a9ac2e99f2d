"""Autopilot bridge: a pose estimate to PX4 or ArduPilot as ODOMETRY, and the autopilot's telemetry back.

ODOMETRY is sent at `rate_hz` (30–50 Hz, PX4's recommendation; both autopilots need ≥ 4–5 Hz) from the
latest estimate, with estimator_type VIO (3; PX4 EKF2 takes only VISION or VIO), frame LOCAL_NED, child
BODY_FRD, `quality` 1..100 from the position covariance (−1 when the estimate says "lost", 0 when its
covariance is unknown) and `reset_counter` bumped whenever the estimate jumps (position by more than
`reset_jump_m` or attitude by more than `reset_jump_rad` between consecutive estimates, or a status
"reset"), so the EKF resets instead of rejecting the jump. The bridge runs as component 197 (visual-
inertial odometry) beside the autopilot (component 1) and sends its own HEARTBEAT.

With a wind estimate (`observe_wind`, a run's `trajectories/wind.csv`) the bridge also sends WIND_COV #231
(`twin_link.wind_cov`, NED) once per `wind_period_s` (1 Hz) from the latest one, at the height of the latest
pose estimate above `origin_altitude_m`.

`shadow=True` writes nothing to the autopilot: every message it would send is logged (and kept, bounded)
instead. Telemetry read back: HEARTBEAT, ATTITUDE, LOCAL_POSITION_NED, ODOMETRY, ESTIMATOR_STATUS,
STATUSTEXT, latest of each kept. No PX4 or ArduPilot was run in skytwin's tests (see README).
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Iterable
from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

from skytwin.core.errors import LinkError
from skytwin.core.measurements import PoseEstimate, WindEstimate
from skytwin.twin_link import codec
from skytwin.twin_link.endpoint import MavEndpoint, PeerId
from skytwin.twin_link.mav import mavlink
from skytwin.twin_link.options import BridgeOptions
from skytwin.twin_link.twin import quality_from_covariance
from skytwin.twin_link.wind_cov import WindCovStream

log = logging.getLogger(__name__)

TELEMETRY = ("HEARTBEAT", "ATTITUDE", "LOCAL_POSITION_NED", "ODOMETRY", "ESTIMATOR_STATUS", "STATUSTEXT",
             "SYS_STATUS", "GLOBAL_POSITION_INT")


def _angle_between(q1: np.ndarray, q2: np.ndarray) -> float:
    r1 = Rotation.from_quat([q1[1], q1[2], q1[3], q1[0]])
    r2 = Rotation.from_quat([q2[1], q2[2], q2[3], q2[0]])
    return float((r1.inv() * r2).magnitude())


class AutopilotBridge:
    """Estimates in, ODOMETRY (VIO) out at a fixed rate; see the module docstring."""

    def __init__(self, options: BridgeOptions, key: bytes | None = None,
                 origin_altitude_m: float | None = None) -> None:
        self.options = options
        self.endpoint = MavEndpoint(options.url, options.system_id, options.component_id, key,
                                    peers=[PeerId(options.system_id, None)], source="bridge --autopilot")
        self.reset_counter = 0
        self.telemetry: dict[str, object] = {}
        self.shadow_log: deque[str] = deque(maxlen=1000)
        self.sent_odometry = 0
        self.sent_wind = 0
        self.origin_altitude_m = origin_altitude_m
        self.wind_stream = WindCovStream()
        self._wind: WindEstimate | None = None
        self._next_wind = -float("inf")
        self._last: PoseEstimate | None = None
        self._next_heartbeat = 0.0
        self._opened = False

    def __enter__(self) -> AutopilotBridge:
        if not self.options.shadow:
            self.endpoint.open()
            self._opened = True
        return self

    def __exit__(self, *exc) -> None:
        self.endpoint.close()

    def quality(self, est: PoseEstimate) -> int:
        if est.status == "lost":
            return -1
        return quality_from_covariance(est.covariance, self.options.quality_sigma_m)

    def observe(self, est: PoseEstimate) -> None:
        """Take a new estimate; bumps reset_counter on a jump."""
        last = self._last
        if last is not None:
            jump_m = float(np.linalg.norm(est.position_world - last.position_world))
            jump_rad = _angle_between(last.quat_wxyz, est.quat_wxyz)
            if est.status == "reset" or jump_m > self.options.reset_jump_m or jump_rad > self.options.reset_jump_rad:
                self.reset_counter = (self.reset_counter + 1) % 256
                log.info("estimate jumped %.2f m / %.3f rad at t=%.3f s: reset_counter → %d", jump_m, jump_rad, est.t,
                         self.reset_counter)
        self._last = est

    def observe_wind(self, wind: WindEstimate) -> None:
        """Take a new wind estimate [m/s, ENU]; sent as WIND_COV at the next due tick."""
        if self.origin_altitude_m is None:
            raise LinkError("bridge: a wind estimate needs the ENU origin's altitude (--origin) for WIND_COV wind_alt")
        self._wind = wind

    def odometry_for(self, est: PoseEstimate):
        return codec.odometry(est, estimator_type=mavlink.MAV_ESTIMATOR_TYPE_VIO, quality=self.quality(est),
                              reset_counter=self.reset_counter)

    def _send(self, msg) -> None:
        if self.options.shadow:
            line = f"shadow: would send {msg}"
            self.shadow_log.append(line)
            log.info("%s", line)
        else:
            self.endpoint.send(msg)

    def tick(self, t: float) -> None:
        """Send the ODOMETRY for the latest estimate, stamped `t` [s] (and a HEARTBEAT when due)."""
        if t >= self._next_heartbeat:
            self._send(codec.heartbeat(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID))
            self._next_heartbeat = t + self.options.heartbeat_period_s
        if self._last is None:
            return
        est = self._last
        self._send(self.odometry_for(replace(est, t=t)))
        self.sent_odometry += 1
        if self._wind is not None and t >= self._next_wind:
            altitude = self.origin_altitude_m + float(est.position_world[2])
            self._send(self.wind_stream.message(replace(self._wind, t=t), altitude))
            self.sent_wind += 1
            self._next_wind = t + self.options.wind_period_s

    def read_telemetry(self, timeout_s: float = 0.0) -> None:
        if not self._opened:
            return  # shadow: the autopilot's connection is never opened
        for msg in self.endpoint.poll(timeout_s):
            if msg.get_type() in TELEMETRY:
                self.telemetry[msg.get_type()] = msg

    def run(self, estimates: Iterable[PoseEstimate], speed: float = 1.0,
            winds: Iterable[WindEstimate] = ()) -> None:
        """Replay `estimates` (and `winds`) on the wall clock, sending ODOMETRY at `rate_hz` from the latest
        estimate and WIND_COV once per `wind_period_s` from the latest wind."""
        items = iter(estimates)
        wind_items = iter(winds)
        pending_wind = next(wind_items, None)
        pending = next(items, None)
        if pending is None:
            return
        t0, wall0 = pending.t, time.monotonic()
        period = 1.0 / self.options.rate_hz
        next_tick = t0
        while pending is not None or (self._last is not None and next_tick <= self._last.t):
            t = t0 + speed * (time.monotonic() - wall0)
            while pending is not None and pending.t <= t:
                self.observe(pending)
                pending = next(items, None)
            while pending_wind is not None and pending_wind.t <= t:
                self.observe_wind(pending_wind)
                pending_wind = next(wind_items, None)
            if t >= next_tick:
                self.tick(next_tick)
                next_tick += period
            self.read_telemetry(0.0)
            time.sleep(max(0.0, min(period, (next_tick - t) / speed)) if next_tick > t else 0.0)
