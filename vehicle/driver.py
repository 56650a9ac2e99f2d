"""FlightDriver: trajectory → controller → simulator at the physics rate, with sensor hooks.

The simulator steps at 800 Hz (1.25 ms). The controller runs every `physics_rate / controller_rate`
steps (its rate comes from `ControllerOptions.rate_hz` and must divide the physics rate) and its rotor
commands are held in between. Setpoints come from the trajectory, sampled in vectorised chunks on the
controller's time grid.

Sensors attach in either of two ways, both exactly on physics steps (t = k·dt, k an integer):
- push: `add_hook(rate_hz, fn)` calls `fn(t, driver)` every 1/rate_hz, the first time at t = 0; the
  rate must divide 800 Hz (IMU 100/200/400 Hz, camera 20 Hz, GPS 1 Hz are fine). Read the truth with
  `driver.sim.state()` inside the hook.
- pull: `run_until(t)`, then `state()`; or `iter_states(rate_hz, t_end)` yielding BodyStates.
At a time t_k the order is: the physics step ending at t_k, the hooks due at t_k, then (in the next
`step()`) the controller at t_k. So an estimate pushed to an `EstimateSource` from a hook at t_k is
already used by the controller at t_k.

A source with a `ready` attribute that is False (an `EstimateSource` before its first estimate) keeps the
motors off: the vehicle waits on the ground while the trajectory's clock runs.

`LiveSetpoints` instead of a `Trajectory` flies setpoints pushed while flying (the twin's case: they
arrive over the link).

Logs: `setpoint_log()` (SetpointArrays at the controller rate, what the controller was asked) and
`actuator_log()` (t, u (N×4)), as `setpoints()` / `actuator_commands()` lists of the core types.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np

from skytwin.core.errors import VehicleError
from skytwin.core.measurements import ActuatorCommand, BodyState, Setpoint
from skytwin.vehicle.controller import CascadeController
from skytwin.vehicle.sim import QuadrotorSim
from skytwin.vehicle.state_source import StateSource, TruthSource
from skytwin.vehicle.trajectory import LiveSetpoints, SetpointArrays, Trajectory

Hook = Callable[[float, "FlightDriver"], None]


def steps_per_period(rate_hz: float, physics_dt_s: float, what: str) -> int:
    """Physics steps per period of `rate_hz`; raises VehicleError unless the rate divides the physics rate."""
    if not isinstance(rate_hz, int | float) or not math.isfinite(rate_hz) or rate_hz <= 0:
        raise VehicleError(f"{what}: rate must be a positive number [Hz], got {rate_hz!r}")
    n = round(1.0 / (rate_hz * physics_dt_s))
    if n < 1 or abs(n * rate_hz * physics_dt_s - 1.0) > 1e-9:
        raise VehicleError(
            f"{what}: {rate_hz} Hz does not land on physics steps of {physics_dt_s * 1e3:g} ms "
            f"(it must divide {1.0 / physics_dt_s:g} Hz)"
        )
    return n


class FlightDriver:
    """Fly `trajectory` with `controller` on `sim`; `source` is the controller's state input (truth by default).

    With `reset_sim` (default) the simulator is reset to the trajectory's start: on the ground if it
    starts below 0.1 m, else airborne at hover.
    """

    CHUNK = 2048  # controller steps of setpoints sampled at once

    def __init__(
        self,
        sim: QuadrotorSim,
        controller: CascadeController,
        trajectory: Trajectory | LiveSetpoints,
        source: StateSource | None = None,
        *,
        reset_sim: bool = True,
    ) -> None:
        self.sim, self.controller, self.trajectory = sim, controller, trajectory
        self.source = source if source is not None else TruthSource(sim)
        self.control_every = steps_per_period(controller.options.rate_hz, sim.dt, "controller")
        self.control_dt = self.control_every * sim.dt
        if abs(self.control_dt - controller.dt) > 1e-12:
            raise VehicleError(f"controller dt {controller.dt} s differs from the driver's {self.control_dt} s")
        if reset_sim:
            p, yaw = trajectory.start_position, trajectory.start_yaw
            sim.reset(tuple(p), yaw, airborne=bool(p[2] > 0.1))
        controller.reset()
        self._hooks: list[tuple[int, Hook]] = []
        self._chunks: list[SetpointArrays] = []
        self._rows: tuple[list, list, list, list] | None = None
        self._u = np.zeros(4)
        self._u_t = np.zeros(1024)
        self._u_log = np.zeros((1024, 4))
        self._n_control = 0
        self._fired_zero = False
        self._live = isinstance(trajectory, LiveSetpoints)
        self._live_log: list[tuple[float, list, list, list, float]] = []

    # ---- hooks ----------------------------------------------------------------------------------------------
    def add_hook(self, rate_hz: float, fn: Hook) -> None:
        """Call `fn(t, driver)` every 1/`rate_hz` s on physics steps, first at t = 0 (or at the current time
        if that is on the hook's grid)."""
        self._hooks.append((steps_per_period(rate_hz, self.sim.dt, "hook"), fn))

    def _fire(self, k: int) -> None:
        t = k * self.sim.dt
        for every, fn in self._hooks:
            if k % every == 0:
                fn(t, self)

    # ---- stepping -------------------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.sim.t

    def _setpoint_rows(self, j: int) -> tuple[list, list, list, float]:
        chunk_index, i = divmod(j, self.CHUNK)
        while len(self._chunks) <= chunk_index:
            start = len(self._chunks) * self.CHUNK
            times = (start + np.arange(self.CHUNK)) * self.control_dt
            chunk = self.trajectory.sample(times)
            finite = np.isfinite(chunk.position).all(axis=1) & np.isfinite(chunk.velocity).all(axis=1)
            if not finite.all():
                bad = int(np.argmax(~finite))
                raise VehicleError(f"trajectory {self.trajectory.name!r}: non-finite setpoint at t={times[bad]:.4f} s")
            self._chunks.append(chunk)
            self._rows = None
        if self._rows is None or self._rows_index != chunk_index:
            c = self._chunks[chunk_index]
            self._rows = (c.position.tolist(), c.velocity.tolist(), c.acceleration.tolist(), c.yaw.tolist())
            self._rows_index = chunk_index
        p, v, a, yaw = self._rows
        return p[i], v[i], a[i], yaw[i]

    def _control(self, k: int) -> None:
        j = k // self.control_every
        t = k * self.sim.dt
        if self._live:
            p, v, a, yaw = self.trajectory.current(t)
            self._live_log.append((t, p, v, a, yaw))
        else:
            p, v, a, yaw = self._setpoint_rows(j)
        if self.trajectory.motors_enabled(t) and getattr(self.source, "ready", True):
            self._u = self.controller.update_raw(self.source.control_state(t), p, v, a, yaw)
        else:
            self._u = np.zeros(4)
            self.controller.reset()
        n = self._n_control
        if n >= len(self._u_t):
            self._u_t = np.concatenate([self._u_t, np.zeros(len(self._u_t))])
            self._u_log = np.concatenate([self._u_log, np.zeros_like(self._u_log)])
        self._u_t[n] = t
        self._u_log[n] = self._u
        self._n_control = n + 1

    def step(self) -> None:
        """One physics step: controller (on its grid), simulator, then the hooks due at the new time."""
        k = self.sim.step_count
        if not self._fired_zero:
            self._fired_zero = True
            self._fire(k)
        if k % self.control_every == 0:
            self._control(k)
            self.sim.set_command(self._u)
        self.sim.step()
        self._fire(k + 1)

    def run_until(self, t: float) -> None:
        """Step until the simulation time reaches `t` [s] (to the nearest physics step)."""
        target = round(t / self.sim.dt)
        while self.sim.step_count < target:
            self.step()

    def run(self, extra_s: float = 0.0) -> None:
        """Fly the whole trajectory (plus `extra_s`)."""
        self.run_until(self.trajectory.duration_s + extra_s)

    def state(self) -> BodyState:
        return self.sim.state()

    def iter_states(self, rate_hz: float, t_end: float) -> Iterator[BodyState]:
        """Fly on and yield the truth every 1/`rate_hz` s up to `t_end` (from the current time if on the grid)."""
        every = steps_per_period(rate_hz, self.sim.dt, "iter_states")
        end = round(t_end / self.sim.dt)
        while self.sim.step_count <= end:
            if self.sim.step_count % every == 0:
                yield self.sim.state()
            if self.sim.step_count == end:
                break
            self.step()

    # ---- logs -----------------------------------------------------------------------------------------------
    def setpoint_log(self) -> SetpointArrays:
        """The setpoints the controller was given so far (controller rate)."""
        n = self._n_control
        if self._live and n:
            t, p, v, a, yaw = zip(*self._live_log, strict=True)
            return SetpointArrays(np.array(t), np.array(p), np.array(v), np.array(a), np.array(yaw))
        if not self._chunks or n == 0:
            empty = np.zeros((0, 3))
            return SetpointArrays(np.zeros(0), empty, empty, empty, np.zeros(0))
        cat = [np.concatenate([getattr(c, f) for c in self._chunks])[:n] for f in ("t", "position", "velocity",
                                                                                     "acceleration", "yaw")]
        return SetpointArrays(*cat)

    def actuator_log(self) -> tuple[np.ndarray, np.ndarray]:
        """(t (N,), u (N, 4)) of every controller output so far."""
        n = self._n_control
        return self._u_t[:n].copy(), self._u_log[:n].copy()

    def setpoints(self) -> list[Setpoint]:
        log = self.setpoint_log()
        return [log.setpoint(i) for i in range(len(log))]

    def actuator_commands(self) -> list[ActuatorCommand]:
        t, u = self.actuator_log()
        return [ActuatorCommand(float(ti), ui) for ti, ui in zip(t, u, strict=True)]
