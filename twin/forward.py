"""Open-loop forward runs of the nominal twin, for scoring its predicted displacement.

From an estimate at t (position, attitude, velocity; world ENU, body FLU) a fresh `MujocoTwinPredictor`
(nominal parameters, still air, the vehicle's controller) is initialised on that estimate alone and flies
the mission's setpoints, fed at `setpoint_rate_hz` as the loop feeds them, to t + max(horizons). Nothing
after t re-synchronises it: its displacement p_twin(t+h) − p_est(t) uses only what was known at t (the
estimate and the mission plan, which the setpoint baseline also uses). The controller starts with zero
integrators and the body rate at zero (the record carries no gyro). It is not trimmed to the estimate's tilt
(`TwinPredictorOptions.trim_to_attitude`): one estimate's tilt holds its transient and its noise as well as the
vehicle's trim, and an integrator set from it carries them for seconds (measured: worse at 1 and 3 s).

Each run costs ≈ max(horizons) × 800 physics steps, so the caller subsamples the start times.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from skytwin.core.measurements import PoseEstimate, Setpoint

if TYPE_CHECKING:
    from skytwin.vehicle.sim import QuadrotorSim


def twin_displacements(start: PoseEstimate, setpoint_at: Callable[[float], Setpoint], horizons_s: Sequence[float],
                       setpoint_rate_hz: float = 50.0, params=None, options=None,
                       sim: QuadrotorSim | None = None) -> np.ndarray:
    """The twin's predicted displacement [m] (len(horizons_s) × 3, world ENU) over each horizon from `start`:
    predicted p(t+h) − the position the twin started from (`start`'s, or on the ground if `start` is below
    it). `setpoint_at(t)` is the mission's setpoint at t; `params` the nominal `VehicleParams` (default: the
    predictor's nominal set; pass it to load it once); `sim` a `still_air_sim(params)` to reuse from one
    run to the next (reset at the start, so the result is the same as with a new one)."""
    from skytwin.twin.predictor import MujocoTwinPredictor, TwinPredictorOptions

    o = options or TwinPredictorOptions(rollout=False, use_imu_rate=False, trim_to_attitude=False)
    twin = MujocoTwinPredictor(o, params=params, sim=sim)
    t0 = float(start.t)
    horizons = np.asarray(horizons_s, dtype=float)
    k = int(np.floor(t0 * setpoint_rate_hz + 1e-9))
    k_end = int(np.ceil((t0 + horizons.max()) * setpoint_rate_hz - 1e-9))
    for i in range(k, k_end + 1):
        twin.update_setpoint(setpoint_at(i / setpoint_rate_hz))
    twin.update_estimate(start)
    # the state the twin started from: the estimate's, unless that was inside the ground, where the twin
    # starts on it instead (`MujocoTwinPredictor._above_ground`); the displacement is the twin's own motion
    p0 = np.asarray(twin.base.position_world if twin.base is not None else start.position_world, dtype=float)
    out = np.full((len(horizons), 3), np.nan)
    for j in np.argsort(horizons):  # time only moves forward
        pred = twin.predict(t0 + float(horizons[j]))
        if pred is not None:
            out[j] = np.asarray(pred.position_world, dtype=float) - p0
    return out
