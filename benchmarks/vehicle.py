"""Benchmark: vehicle physics + controller speed, one process, one core.

Run:  .venv/bin/python benchmarks/vehicle.py [--sim-seconds 60] [--repeats 3]

Rows (each flies `--sim-seconds` of simulated time; the median over `--repeats` runs is reported):
- floor: a plain MuJoCo `mj_step` loop on the same model, constant ctrl, no Python per step beyond the
  loop (the cheapest any Python driver of this model can be);
- sim: `QuadrotorSim.step()` with body drag and gusty wind, constant commands (no controller);
- flight: `FlightDriver` = trajectory + cascade PID + sim on the 3 m/s figure-eight, nominal vehicle in
  still air, controller at 400 Hz (the default) and 800 Hz;
- flight real: the same with the drawn real vehicle of seed 1000 (parameter errors + wind), 400 Hz,
  with a 400 Hz hook reading `sim.state()` as the IMU would.
Per-step cost = wall time / physics steps (800 per simulated second). Target: ≥ 50× real time.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import mujoco

from skytwin.vehicle.controller import CascadeController, ControllerOptions
from skytwin.vehicle.driver import FlightDriver
from skytwin.vehicle.params import load_nominal_params
from skytwin.vehicle.patterns import figure_eight
from skytwin.vehicle.sim import QuadrotorSim
from skytwin.vehicle.truth import draw_truth


def _floor(sim_s: float) -> float:
    params = load_nominal_params()
    sim = QuadrotorSim(params)
    sim.reset((0.0, 0.0, 500.0), airborne=True)
    model, data = sim.model, sim.data
    data.ctrl[:] = params.hover_throttle
    steps = round(sim_s / sim.dt)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return time.perf_counter() - t0


def _sim_only(sim_s: float) -> float:
    truth = draw_truth(1000)
    sim = QuadrotorSim(truth.params, truth.make_wind())
    sim.reset((0.0, 0.0, 500.0), airborne=True)
    sim.set_command([truth.params.hover_throttle] * 4)
    steps = round(sim_s / sim.dt)
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    return time.perf_counter() - t0


def _flight(sim_s: float, rate_hz: float, real: bool) -> float:
    nominal = load_nominal_params()
    if real:
        truth = draw_truth(1000)
        sim = QuadrotorSim(truth.params, truth.make_wind())
    else:
        sim = QuadrotorSim(nominal)
    driver = FlightDriver(sim, CascadeController(nominal, ControllerOptions(rate_hz=rate_hz)), figure_eight())
    if real:
        driver.add_hook(400, lambda t, d: d.sim.state())
    t0 = time.perf_counter()
    driver.run_until(sim_s)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-seconds", type=float, default=60.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core
    steps = round(args.sim_seconds * 800)
    rows = [
        ("floor: bare mj_step loop", lambda: _floor(args.sim_seconds)),
        ("sim: QuadrotorSim.step (drag + wind)", lambda: _sim_only(args.sim_seconds)),
        ("flight: driver + PID 400 Hz, still air", lambda: _flight(args.sim_seconds, 400.0, False)),
        ("flight: driver + PID 800 Hz, still air", lambda: _flight(args.sim_seconds, 800.0, False)),
        ("flight real: PID 400 Hz, errors + wind + 400 Hz state hook", lambda: _flight(args.sim_seconds, 400.0, True)),
    ]
    print(f"vehicle benchmark: {args.sim_seconds:g} s simulated per run, median of {args.repeats}; "
          f"python {platform.python_version()}, mujoco {mujoco.__version__}, {os.cpu_count()} cores on the machine, "
          f"pinned to one")
    print(f"{'case':<62} {'µs/step':>8} {'× real time':>12}")
    for name, fn in rows:
        wall = statistics.median(fn() for _ in range(args.repeats))
        print(f"{name:<62} {wall / steps * 1e6:8.1f} {args.sim_seconds / wall:12.1f}")


if __name__ == "__main__":
    main()
