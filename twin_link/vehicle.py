"""The vehicle's endpoint: streams its estimate, setpoints and IMU to the twin and collects predictions.

Sent, per input (skytwin ENU/FLU in, MAVLink NED/FRD out via `codec`):
- PoseEstimate → ODOMETRY #331 (+ LOCAL_POSITION_NED, ATTITUDE_QUATERNION, and GLOBAL_POSITION_INT when
  a geodetic origin is known). Velocity is the estimate's, else the causal backward difference of the
  last two estimates; body rates are the latest IMU gyro.
- Setpoint → POSITION_TARGET_LOCAL_NED. ImuSample → HIGHRES_IMU.
- HEARTBEAT (quadrotor; autopilot GENERIC as component 1, onboard controller as 197) and TIMESYNC.

- WindEstimate → WIND_COV #231 (`send_wind`, at the caller's rate: the closed loop sends 1 Hz), from the
  vehicle, where the estimate is made, to the twin, the ground station (`twin_link.wind_cov`).

Received: the twin's ODOMETRY predictions (quality −1 means "no prediction yet"), TIMESYNC.

The core takes plain iterables of measurements (no dataset reader). `run_realtime` paces them on the
wall clock; `run_lockstep` steps on simulation time and waits for the twin's answer to every estimate,
so a run through the link is deterministic.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator

import numpy as np

from skytwin.core.errors import LinkError
from skytwin.core.measurements import ImuSample, PoseEstimate, Setpoint, WindEstimate
from skytwin.twin_link import codec
from skytwin.twin_link.endpoint import MavEndpoint, PeerId
from skytwin.twin_link.link_health import AnswerWatch
from skytwin.twin_link.mav import COMP_AUTOPILOT, mavlink
from skytwin.twin_link.options import VehicleLinkOptions
from skytwin.twin_link.timesync import SimClock, TimeSync
from skytwin.twin_link.wind_cov import WindCovStream

log = logging.getLogger(__name__)

Item = PoseEstimate | Setpoint | ImuSample
_ORDER = {ImuSample: 0, Setpoint: 1, PoseEstimate: 2}


def merge_streams(*streams: Iterable[Item]) -> Iterator[Item]:
    """Merge time-ordered streams into one, by `t`; at equal t: IMU, then setpoint, then estimate."""
    counter = itertools.count()
    keyed = [((item.t, _ORDER[type(item)], next(counter), item) for item in s) for s in streams]
    for *_, item in heapq.merge(*keyed):
        yield item


class ReplayClock:
    """Dataset time [s] replayed on the wall clock: t = t_start + speed·(monotonic − start)."""

    def __init__(self, t_start: float, speed: float = 1.0) -> None:
        self.t_start, self.speed = t_start, speed
        self.wall0 = time.monotonic()

    @property
    def t(self) -> float:
        return self.t_start + self.speed * (time.monotonic() - self.wall0)

    def now_ns(self) -> int:
        return int(round(self.t * 1e9))


class VehicleLink:
    """Vehicle side of the twin link on an open-able `MavEndpoint` (see module docstring)."""

    def __init__(self, options: VehicleLinkOptions, key: bytes | None,
                 on_prediction: Callable[[PoseEstimate], None] | None = None) -> None:
        self.options = options
        twin = PeerId(options.twin_system_id, options.twin_component_id)
        self.endpoint = MavEndpoint(options.url, options.system_id, options.component_id, key, peers=[twin],
                                    source="vehicle --connect")
        self.clock: SimClock | ReplayClock = SimClock()
        self.timesync = TimeSync(self.clock)
        self.predictions: deque[PoseEstimate] = deque(maxlen=options.max_predictions)
        self.on_prediction = on_prediction
        self.no_prediction = 0  #: answers with quality −1 (the twin had nothing to predict from yet)
        self.prediction_count = 0  #: predictions received in total (`predictions` keeps the latest only)
        self.twin_heartbeats = 0
        self.handler_errors = 0
        self._last_est: PoseEstimate | None = None
        self._last_gyro: np.ndarray | None = None
        self._next_heartbeat = 0.0
        self._next_timesync = 0.0
        self._answered_usec: int | None = None
        self.sent_estimates = 0
        self.sent_winds = 0
        self.wind_stream = WindCovStream()
        #: ODOMETRY `reset_counter` of each answer, by its time_usec (the twin's re-sync count up to that estimate)
        self.reset_counters: dict[int, int] = {}
        self.answer_watch = AnswerWatch(f"vehicle --connect {options.url}", options.answer_timeout_s)

    def __enter__(self) -> VehicleLink:
        self.endpoint.open()
        return self

    def __exit__(self, *exc) -> None:
        self.endpoint.close()

    # -- what goes out ---------------------------------------------------------------------------
    def _heartbeat(self):
        if self.options.component_id == COMP_AUTOPILOT:
            return codec.heartbeat(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC)
        return codec.heartbeat(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID)

    def service(self, t: float) -> None:
        """HEARTBEAT and TIMESYNC when due at time `t` [s, this vehicle's clock]."""
        if t >= self._next_heartbeat:
            self.endpoint.send(self._heartbeat())
            self._next_heartbeat = t + self.options.heartbeat_period_s
        if t >= self._next_timesync:
            self.endpoint.send(self.timesync.request())
            self._next_timesync = t + self.options.timesync_period_s

    def emit(self, item: Item) -> None:
        """Send one measurement as its MAVLink message(s)."""
        send = self.endpoint.send
        if isinstance(item, ImuSample):
            self._last_gyro = np.asarray(item.gyro_rad_s)
            send(codec.highres_imu(item))
        elif isinstance(item, Setpoint):
            send(codec.position_target(item))
        elif isinstance(item, PoseEstimate):
            velocity = item.velocity_world
            last = self._last_est
            if velocity is None and last is not None and item.t > last.t:
                velocity = (item.position_world - last.position_world) / (item.t - last.t)
            self._last_est = item
            send(codec.odometry(item, velocity_world=velocity, rate_flu=self._last_gyro))
            send(codec.local_position_ned(item, velocity))
            send(codec.attitude_quaternion(item, self._last_gyro))
            if self.options.origin is not None:
                o = self.options.origin
                send(codec.global_position_int(item, velocity, codec.GeoOrigin(o.latitude, o.longitude, o.altitude)))
            self.sent_estimates += 1
        else:
            raise LinkError(f"vehicle stream: cannot send a {type(item).__name__} (expected PoseEstimate, "
                            "Setpoint or ImuSample)")

    def send_wind(self, wind: WindEstimate, altitude_m: float) -> None:
        """Send a wind estimate [m/s, ENU] at `altitude_m` [m] as WIND_COV (on simulation time in lock-step)."""
        if isinstance(self.clock, SimClock):
            self.clock.t = max(self.clock.t, wind.t)
        self.endpoint.send(self.wind_stream.message(wind, altitude_m))
        self.sent_winds += 1
        self.pump(0.0)

    # -- what comes in ---------------------------------------------------------------------------
    def handle(self, msg) -> None:
        kind = msg.get_type()
        if kind == "ODOMETRY":
            self._answered_usec = msg.time_usec
            self.reset_counters[msg.time_usec] = msg.reset_counter
            if msg.quality < 0:
                self.no_prediction += 1
                return
            try:
                prediction = codec.estimate_from_odometry(msg, status="twin")
            except LinkError as error:
                log.warning("ignored a twin prediction: %s", error)
                return
            self.predictions.append(prediction)
            self.prediction_count += 1
            if self.on_prediction is not None:
                self.on_prediction(prediction)
        elif kind == "TIMESYNC":
            reply = self.timesync.handle(msg)
            if reply is not None:
                self.endpoint.send(reply)
        elif kind == "HEARTBEAT":
            self.twin_heartbeats += 1

    def pump(self, timeout_s: float = 0.0) -> int:
        msgs = self.endpoint.poll(timeout_s)
        self.answer_watch.tick(time.monotonic(), self.sent_estimates, self.endpoint.counters.accepted,
                               self.endpoint.counters)
        for msg in msgs:
            try:
                self.handle(msg)
            except Exception as error:  # noqa: BLE001 - one bad message must not stop the vehicle
                self.handler_errors += 1
                if self.handler_errors <= 10:
                    log.warning("vehicle: %s from the twin could not be handled: %r", msg.get_type(), error)
        return len(msgs)

    # -- drivers ---------------------------------------------------------------------------------
    def run_lockstep(self, items: Iterable[Item]) -> None:
        """Step on simulation time; after each estimate wait for the twin's answer stamped with its time_usec.

        No wall-clock timeout shapes the result: the only wall-clock bound is `lockstep_guard_s`, which
        raises LinkError (a dead twin), never skips.
        """
        if not isinstance(self.clock, SimClock):
            raise LinkError("vehicle: run_lockstep needs the simulation clock")
        for item in items:
            self.send(item)
            if isinstance(item, PoseEstimate):
                self.await_answer(item.t)
        self.barrier()

    def send(self, item: Item) -> None:
        """Send one item on simulation time: the clock moves to its time, then heartbeat/timesync if due,
        the item, and whatever has arrived is handled."""
        self.clock.t = item.t
        self.service(item.t)
        self.emit(item)
        self.pump(0.0)

    def await_answer(self, t: float) -> None:
        """Wait (lock-step) for the twin's answer to the estimate at `t` [s]; LinkError past the guard."""
        want = codec.t_to_usec(t)
        self._await(lambda: self._answered_usec == want, f"the estimate at t={t:.6f} s")

    def barrier(self) -> None:
        """The closing TIMESYNC: the twin answers in order, so once it is back the twin has seen everything."""
        replies = self.timesync.replies
        self.endpoint.send(self.timesync.request())
        self._await(lambda: self.timesync.replies > replies, "the closing TIMESYNC")

    def _await(self, done: Callable[[], bool], what: str) -> None:
        deadline = time.monotonic() + self.options.lockstep_guard_s
        while not done():
            if time.monotonic() > deadline:
                counters = self.endpoint.counters.as_dict()
                raise LinkError(f"vehicle lock-step: no answer from the twin to {what} within "
                                f"{self.options.lockstep_guard_s:g} s (wall); counters {counters}")
            self.pump(0.05)

    def run_realtime(self, items: Iterable[Item], speed: float = 1.0, drain_s: float = 0.2) -> None:
        """Replay `items` paced on the wall clock (`speed`× real time), as a live vehicle would send them."""
        iterator = iter(items)
        first = next(iterator, None)
        if first is None:
            return
        self.clock = ReplayClock(first.t, speed)
        self.timesync.clock = self.clock
        for item in itertools.chain([first], iterator):
            while True:
                ahead = (item.t - self.clock.t) / speed
                self.service(self.clock.t)
                if ahead <= 0:
                    break
                self.pump(min(ahead, 0.02))
            self.emit(item)
            self.pump(0.0)
        end = time.monotonic() + drain_s
        while time.monotonic() < end:
            self.pump(0.02)
