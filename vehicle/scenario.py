"""Scenario adapters: a `skytwin.core.scenario.Scenario` → the vehicle's truth, simulator and trajectory.

The scenario's `vehicle.parameter_errors` and `wind` sections are the vehicle's `ParameterErrorOptions`
and `WindOptions` structs themselves. The trajectory section (see `TrajectoryConfig`) maps onto
`skytwin.vehicle.patterns`: a running-track loop of `track_straight_m`/`track_radius_m` about
`center_m`, a figure-eight of `figure8_half_size_m`, a lawn-mower survey, the aggressive figure-eight
sized for `tilt_deg` at `speed_m_s`, or a hover; all inside a take-off/landing mission.
"""

from __future__ import annotations

import math

import numpy as np

from skytwin.core.frames import STANDARD_GRAVITY_M_S2
from skytwin.core.scenario import Scenario, TrajectoryConfig
from skytwin.vehicle.params import VehicleParams, load_nominal_params
from skytwin.vehicle.patterns import aggressive_path, figure_eight_path, hover, lawnmower_path, mission, track_path
from skytwin.vehicle.sim import QuadrotorSim
from skytwin.vehicle.trajectory import SplinePath, Trajectory
from skytwin.vehicle.truth import TruthOptions, VehicleTruth, draw_truth


def truth_options_from_scenario(scenario: Scenario) -> TruthOptions:
    return TruthOptions(parameter_errors=scenario.vehicle.parameter_errors, wind=scenario.wind)


def nominal_params_from_scenario(scenario: Scenario) -> VehicleParams:
    """What the twin and the estimators know."""
    return load_nominal_params(scenario.vehicle.params)


def truth_from_scenario(scenario: Scenario) -> VehicleTruth:
    """The real vehicle of the scenario's seed (write `truth_params_dict` of it to truth/params.yaml)."""
    return draw_truth(scenario.seed, truth_options_from_scenario(scenario), nominal_params_from_scenario(scenario))


def real_vehicle(
    scenario: Scenario, world_fragment: str = "", asset_fragment: str = ""
) -> tuple[VehicleTruth, QuadrotorSim]:
    """(truth, simulator) of the scenario's real vehicle: true parameters, wind, the scene's geoms."""
    truth = truth_from_scenario(scenario)
    sim = QuadrotorSim(truth.params, truth.make_wind(), world_fragment=world_fragment, asset_fragment=asset_fragment)
    return truth, sim


def trajectory_from_config(config: TrajectoryConfig, duration_s: float) -> Trajectory:
    """The mission of a scenario's trajectory section (`duration_s` is used by `hover` only)."""
    low, high = config.altitude_m
    altitude = (low, high) if low != high else low
    centre = tuple(config.center_m)
    yaw = None if config.yaw_deg is None else math.radians(config.yaw_deg)
    speed, laps = config.speed_m_s, config.laps
    if config.kind == "hover":
        climb_s = high / 1.0 + 2.0
        return hover((centre[0], centre[1], high), duration_s=max(1.0, duration_s - climb_s), yaw_rad=yaw or 0.0)
    track = track_path(
        altitude, straight_m=config.track_straight_m, inner_radius_m=config.track_radius_m, line_offset_m=0.0,
        centre_x_m=config.track_straight_m / 2.0,
    )
    track = SplinePath(track.evaluate(np.linspace(0.0, track.length_m, 400, endpoint=False))[0]
                       + [centre[0], centre[1], 0.0], closed=True)
    half = config.figure8_half_size_m
    eight = figure_eight_path(altitude, half[0], half[1], centre)
    accel = config.max_accel_m_s2
    if config.kind == "laps":
        patterns = [(track, laps)]
    elif config.kind == "figure8":
        patterns = [(eight, laps)]
    elif config.kind == "laps_figure8":
        patterns = [(track, laps), (eight, laps)]
    elif config.kind == "lawnmower":
        patterns = [(lawnmower_path(low, tuple(config.lawnmower_size_m), centre_m=centre), 1.0)]
    else:  # aggressive
        patterns = [(aggressive_path(altitude, speed, config.tilt_deg, centre), laps)]
        accel = max(accel, 0.5 * STANDARD_GRAVITY_M_S2 * math.tan(math.radians(config.tilt_deg)))
    return mission(patterns, speed, max_accel_m_s2=accel, yaw_rad=yaw, name=config.kind)
