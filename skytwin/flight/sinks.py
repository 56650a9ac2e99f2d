"""Where a rig's measurements go: the dataset on disk, the online estimators, or nowhere.

A sink takes the rig's streams as they happen (all times simulation seconds):
- `imu_state(state)`: the body's true state at each IMU instant; a sink that records the IMU measures
  buffered states in batches with its own model (the same numbers as one at a time);
- `mag`, `baro`, `gps`: one sample each, from the stream table in `skytwin.flight.rig`;
- `frame`: one rendered RGB-D frame, one camera period after its exposure (the camera pipeline's latency);
- `finish(driver)` after the flight (the recorded setpoints and rotor commands are in the driver) and
  `abort()` when it failed.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from skytwin.core.measurements import ActuatorCommand, BodyState, RgbdFrame, Setpoint

#: IMU samples measured and written per batch (the IMU model gives the same numbers batched or not)
IMU_BATCH = 256


class Sink:
    """Takes every stream and keeps nothing: the null sink, and the base of the others."""

    def imu_state(self, state: BodyState) -> None:
        """The true state at an IMU instant."""

    def mag(self, sample) -> None:
        """A magnetometer sample (µT, body)."""

    def baro(self, sample) -> None:
        """A barometer sample (Pa)."""

    def gps(self, fix) -> None:
        """A GPS fix (its time is the fix's time of validity)."""

    def frame(self, frame: RgbdFrame) -> None:
        """A rendered RGB-D frame."""

    def wind(self, t: float, wind_world: np.ndarray) -> None:
        """The wind the vehicle met at an IMU instant [m/s, ENU] (truth; not with the older data)."""

    def flush(self) -> None:
        """Write what is buffered (the flight goes on)."""

    def finish(self, driver) -> Path | None:
        """The flight is over; returns the folder written, if any."""
        return None

    def abort(self) -> None:
        """The flight failed: drop what is not committed."""


NullSink = Sink


class DatasetSink(Sink):
    """Records the flight as a dataset (EuRoC + TUM) through a `DatasetWriter`; the IMU is measured here, in
    batches, by `imu_model` (the dataset's `imu0` stream), with the matching ground-truth rows."""

    def __init__(self, writer, imu_model, control_log_rate_hz: float | None = None) -> None:
        self.writer, self.imu_model = writer, imu_model
        #: setpoint0/actuator0 rate [Hz]; None: every control step
        self.control_log_rate_hz = control_log_rate_hz
        self._states: list[BodyState] = []

    def imu_state(self, state: BodyState) -> None:
        self._states.append(state)
        if len(self._states) >= IMU_BATCH:
            self.flush()

    def flush(self) -> None:
        if not self._states:
            return
        states, self._states = self._states, []
        batch = self.imu_model.measure_states(states)
        self.writer.imu_rows(batch.t, batch.gyro_rad_s, batch.accel_m_s2)
        self.writer.groundtruth_rows(batch.t, np.array([s.position_world for s in states]),
                                     np.array([s.quat_wxyz for s in states]),
                                     np.array([s.velocity_world for s in states]),
                                     batch.bias_gyro_rad_s, batch.bias_accel_m_s2)

    def mag(self, sample) -> None:
        self.writer.mag(sample)

    def wind(self, t: float, wind_world: np.ndarray) -> None:
        self.writer.wind(t, wind_world)

    def baro(self, sample) -> None:
        self.writer.baro(sample)

    def gps(self, fix) -> None:
        self.writer.gps(fix)

    def frame(self, frame: RgbdFrame) -> None:
        self.writer.frame(frame)

    def finish(self, driver) -> Path:
        self.flush()
        write_flight_logs(self.writer, driver, self.control_log_rate_hz)
        return self.writer.close()

    def abort(self) -> None:
        self.writer.abort()


def write_flight_logs(writer, driver, rate_hz: float | None = None) -> None:
    """The setpoints a `FlightDriver` was asked to fly and the rotor commands it gave (setpoint0, actuator0).

    `rate_hz` keeps every n-th control step (n = round(1 / (rate_hz · control dt)), from the first): a study's
    flight records them at the rate the twin receives setpoints, which is all a replay of the twin reads,
    at an eighth of the disk of the 400-Hz control log. None keeps every step.
    """
    every = 1 if rate_hz is None else max(1, round(1.0 / (rate_hz * driver.control_dt)))
    log_sp = driver.setpoint_log()
    for i in range(0, len(log_sp), every):
        writer.setpoint(Setpoint(float(log_sp.t[i]), log_sp.position[i], log_sp.velocity[i], float(log_sp.yaw[i]),
                                 log_sp.acceleration[i]))
    t_u, u = driver.actuator_log()
    for ti, ui in zip(t_u[::every], u[::every], strict=True):
        writer.actuator(ActuatorCommand(float(ti), np.clip(ui, 0.0, 1.0)))


class StreamSink(Sink):
    """Hands the streams to in-memory consumers (the online estimators): `mag`, `baro`, `gps` and `frame`
    callables, any of them None. `frame` gets `(frame, last)`, `last` True for the flight's final frame."""

    def __init__(self, *, mag: Callable | None = None, gps: Callable | None = None,
                 frame: Callable[[RgbdFrame, bool], None] | None = None, last_frame_t: float = float("inf"),
                 tolerance_s: float = 1e-9, baro: Callable | None = None) -> None:
        self._mag, self._gps, self._frame, self.last_frame_t = mag, gps, frame, last_frame_t
        self._baro = baro
        #: a frame's stamp may differ from its exposure time by the camera–IMU offset and jitter
        self.tolerance_s = tolerance_s

    def mag(self, sample) -> None:
        if self._mag is not None:
            self._mag(sample)

    def baro(self, sample) -> None:
        if self._baro is not None:
            self._baro(sample)

    def gps(self, fix) -> None:
        if self._gps is not None:
            self._gps(fix)

    def frame(self, frame: RgbdFrame) -> None:
        if self._frame is not None:
            self._frame(frame, frame.t >= self.last_frame_t - self.tolerance_s)


class SampleFrames(Sink):
    """Keeps `n` evenly spaced frames of a flight that will deliver `expected` frames (the report's sample
    frames when no images are written; the same choice as from a recorded dataset's cam0 index)."""

    def __init__(self, expected: int, n: int = 3) -> None:
        self.picks = set(sample_indices(expected, n))
        self.frames: list[RgbdFrame] = []
        self._seen = 0

    def frame(self, frame: RgbdFrame) -> None:
        if self._seen in self.picks:  # copies: the renderer may reuse its buffers
            self.frames.append(RgbdFrame(frame.t, np.array(frame.rgb, copy=True), np.array(frame.depth, copy=True),
                                         frame.intrinsics, frame.depth_scale))
        self._seen += 1


def sample_indices(count: int, n: int = 3) -> list[int]:
    """`n` evenly spaced indices into `count` items, the ends left out."""
    return [int(k) for k in np.linspace(0, count - 1, n + 2)[1:-1].astype(int)] if count else []
