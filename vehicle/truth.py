"""The "real" vehicle is not its twin: per-seed true parameter errors and wind.

`draw_truth(seed)` draws, from the scenario seed, the simulated vehicle's true parameters as relative
errors on the nominal ones (mass, inertia per axis, C_T, C_pow, drag coefficient, motor lag) and the
scenario's wind. Each quantity draws from its own named stream, so they are independent and stable.
The twin and the estimators only ever see `load_nominal_params()`. `truth_params_dict(truth)` gives
the YAML-safe dict for a dataset's `truth/params.yaml` (evaluation only).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from skytwin.core.config import StrictModel
from skytwin.core.scenario import ParameterErrorConfig
from skytwin.core.seeding import stream_rng
from skytwin.vehicle.params import VehicleParams, load_nominal_params, params_from_dict
from skytwin.vehicle.wind import WindModel, WindOptions, draw_mean_wind

INERTIA_Z_CAP = 0.995  # I_z ≤ 0.995·(I_x + I_y) for a drawn true inertia

#: the parameters that get a true error, and where they sit in VehicleParams (section, key[, index])
ERROR_TARGETS: dict[str, tuple] = {
    "mass": ("body", "mass_kg"),
    "inertia_x": ("body", "inertia_kg_m2", 0),
    "inertia_y": ("body", "inertia_kg_m2", 1),
    "inertia_z": ("body", "inertia_kg_m2", 2),
    "thrust_coefficient": ("rotor", "thrust_coefficient"),
    "power_coefficient": ("rotor", "power_coefficient"),
    "drag_coefficient": ("drag", "drag_coefficient"),
    "motor_time_constant": ("rotor", "motor_time_constant_s"),
}


#: the scenario's parameter-error section is the options struct (one definition, in skytwin.core)
ParameterErrorOptions = ParameterErrorConfig


class TruthOptions(StrictModel):
    """How the real vehicle differs from its twin: parameter errors and wind."""

    parameter_errors: ParameterErrorOptions = ParameterErrorOptions()
    wind: WindOptions = WindOptions()


@dataclass(frozen=True)
class VehicleTruth:
    """One scenario's truth: nominal and true parameters, relative errors, and the constant wind [m/s, ENU]."""

    seed: int
    nominal: VehicleParams
    params: VehicleParams
    relative_errors: dict[str, float]
    wind_mean_world: np.ndarray
    options: TruthOptions

    def make_wind(self) -> WindModel:
        """A fresh wind model for this scenario (gusts from stream "vehicle.wind.gusts")."""
        return WindModel.from_options(
            self.options.wind,
            self.wind_mean_world,
            stream_rng(self.seed, "vehicle.wind.gusts"),
            self.params.simulation.physics_dt_s,
        )


def _draw_error(rng: np.random.Generator, sigma: float, floor_fraction: float) -> float:
    if sigma == 0.0:
        return 0.0
    e = float(np.clip(rng.standard_normal(), -3.0, 3.0)) * sigma
    floor = floor_fraction * sigma
    if abs(e) < floor:
        e = floor if e >= 0 else -floor
    return e


def draw_truth(seed: int, options: TruthOptions | None = None, nominal: VehicleParams | None = None) -> VehicleTruth:
    """Draw the real vehicle of scenario `seed`: true parameters and mean wind, deterministically."""
    options = options or TruthOptions()
    nominal = nominal or load_nominal_params()
    data = nominal.to_dict()
    errors: dict[str, float] = {}
    for name, target in ERROR_TARGETS.items():
        rng = stream_rng(seed, f"vehicle.params.{name}")
        e = _draw_error(rng, options.parameter_errors.sigma_for(name), options.parameter_errors.min_fraction_of_sigma)
        errors[name] = e
        section, key, *index = target
        if index:
            values = list(data[section][key])
            values[index[0]] *= 1.0 + e
            data[section][key] = values
        else:
            data[section][key] *= 1.0 + e
    # A quad is nearly flat (I_z ≈ I_x + I_y), so independent per-axis errors can break the triangle
    # inequality; cap I_z just inside it and record the error actually applied.
    ix, iy, iz = data["body"]["inertia_kg_m2"]
    if iz > INERTIA_Z_CAP * (ix + iy):
        iz = INERTIA_Z_CAP * (ix + iy)
        data["body"]["inertia_kg_m2"] = [ix, iy, iz]
        errors["inertia_z"] = iz / nominal.body.inertia_kg_m2[2] - 1.0
    params = params_from_dict(data, f"true vehicle parameters of seed {seed}")
    wind_mean = draw_mean_wind(options.wind, stream_rng(seed, "vehicle.wind.mean"))
    return VehicleTruth(seed, nominal, params, errors, wind_mean, options)


def nominal_truth(nominal: VehicleParams | None = None) -> VehicleTruth:
    """A 'truth' equal to the nominal vehicle in still air (tests, and the twin's own simulator)."""
    nominal = nominal or load_nominal_params()
    exact = ParameterErrorOptions(
        mass=0.0, inertia=0.0, thrust_coefficient=0.0, power_coefficient=0.0, drag_coefficient=0.0,
        motor_time_constant=0.0,
    )
    options = TruthOptions(parameter_errors=exact, wind=WindOptions(enabled=False))
    return VehicleTruth(0, nominal, nominal, dict.fromkeys(ERROR_TARGETS, 0.0), np.zeros(3), options)


def truth_params_dict(truth: VehicleTruth) -> dict[str, Any]:
    """YAML-safe dict for `truth/params.yaml`: true and nominal parameters, errors, wind (evaluation only)."""
    p, n = truth.params, truth.nominal
    return {
        "seed": int(truth.seed),
        "note": "the simulated vehicle's true parameters; the twin and estimators know only `nominal`",
        "true": p.to_dict(),
        "nominal": n.to_dict(),
        "relative_errors": {k: float(v) for k, v in truth.relative_errors.items()},
        "derived": {
            "true_max_thrust_n": float(p.max_thrust_n),
            "nominal_max_thrust_n": float(n.max_thrust_n),
            "true_max_torque_nm": float(p.max_torque_nm),
            "nominal_max_torque_nm": float(n.max_torque_nm),
            "true_hover_throttle": float(p.hover_throttle),
            "nominal_hover_throttle": float(n.hover_throttle),
            "true_drag_factor_kg_m": float(p.drag_factor_kg_m),
        },
        "wind": {
            "mean_world_enu_m_s": [float(v) for v in truth.wind_mean_world],
            "mean_speed_m_s": float(np.linalg.norm(truth.wind_mean_world)),
            "options": truth.options.wind.model_dump(mode="json"),
        },
        "parameter_error_options": truth.options.parameter_errors.model_dump(mode="json"),
    }
