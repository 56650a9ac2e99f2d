"""Draw one sequence's variation from a batch spec: a concrete `Scenario` plus scene and camera settings.

`plan_sequence(spec, base, index)` is a pure function of (spec, base scenario, index): sequence `index`
gets the scenario seed `spec.base_seed + index`, and each knob draws from its own named stream of that
seed (`stream_rng(seed, "batch.<knob>")`), so switching a knob on or off never shifts another one and
the plan of sequence i does not depend on `count`. Drawn floats are rounded (6 significant digits) so
manifests stay readable; the rounded values are the ones used.

IMU grades (continuous-time figures; only the noise and bias terms change, rate and ranges stay):
- consumer: the scenario defaults, MPU-6000-class (docs/DESIGN.md reference numbers).
- tactical: Honeywell HG4930-class MEMS IMU, typical data-sheet figures: gyro angle random walk
  0.04 °/√h (1.16e-5 rad/s/√Hz), in-run bias stability 0.25 °/h (1.21e-6 rad/s); accel velocity
  random walk 0.03 m/s/√h (5.0e-4 m/s²/√Hz), bias stability 25 µg (2.45e-4 m/s²). Quoted from
  memory of the public data sheet: check before relying on them for a study.
"""

from __future__ import annotations

from typing import Any

from pydantic import Field

from skytwin.batch.spec import BatchSpec, Variation
from skytwin.core.config import StrictModel, validate
from skytwin.core.scenario import Scenario, stream_rng

DEFAULT_SUN_AZIMUTH_DEG = 215.0  # scene.layout.generate_layout's defaults
DEFAULT_SUN_ELEVATION_DEG = 48.0
DEFAULT_SCATTERED_TREES = 10
DEFAULT_INFIELD_CONES = 6
DEFAULT_TARGET_MEAN = 0.10  # render.effects.EffectParams.target_mean
#: materials whose baked colour is jittered (every material of the playground)
TINT_MATERIALS = ("asphalt", "bark", "concrete", "cone", "facade", "fence", "foliage", "grass", "metal", "paint",
                  "seats", "track", "wood")

IMU_GRADES: dict[str, dict[str, float]] = {
    "consumer": {"gyro_noise_density": 8.73e-5, "gyro_bias_instability": 2.23e-5,
                 "accel_noise_density": 2.35e-3, "accel_bias_instability": 3.53e-4},
    "tactical": {"gyro_noise_density": 1.16e-5, "gyro_bias_instability": 1.21e-6,
                 "accel_noise_density": 5.0e-4, "accel_bias_instability": 2.45e-4},
}
PARAMETER_ERROR_FIELDS = ("mass", "inertia", "thrust_coefficient", "power_coefficient", "drag_coefficient",
                          "motor_time_constant")
MAX_PARAMETER_SIGMA = 0.3  # ParameterErrorConfig's bound


class SceneVariant(StrictModel):
    """How to build one sequence's playground: layout seed and counts, texture seed, sun, baked light, tint.

    Sun azimuth clockwise from north [deg], elevation [deg]; `lighting` holds the bake's sun/sky colours
    and weights (`skytwin.scene.lighting.Lighting` fields); `tint` per-material RGB multipliers.
    """

    layout_seed: int = Field(ge=0)
    texture_seed: int = Field(ge=0)
    scattered_trees: int = Field(DEFAULT_SCATTERED_TREES, ge=0)
    infield_cones: int = Field(DEFAULT_INFIELD_CONES, ge=0)
    sun_azimuth_deg: float = DEFAULT_SUN_AZIMUTH_DEG
    sun_elevation_deg: float = DEFAULT_SUN_ELEVATION_DEG
    lighting: dict[str, Any] | None = None
    tint: dict[str, tuple[float, float, float]] | None = None


class SequencePlan(StrictModel):
    """Everything one sequence needs: its concrete scenario, scene and camera settings, and the drawn knobs
    in plain words (`knobs`, for the manifest). `effect_params` are `EffectParams` overrides."""

    name: str
    index: int = Field(ge=0)
    seed: int = Field(ge=0)
    duration_s: float = Field(gt=0.0)
    camera: bool
    scenario: Scenario
    scene: SceneVariant
    effect_params: dict[str, float] = Field(default_factory=dict)
    knobs: dict[str, Any] = Field(default_factory=dict)


def sequence_name(index: int) -> str:
    """Folder name of sequence `index`: seq_00000, seq_00001, ..."""
    return f"seq_{index:05d}"


def _r(x: float) -> float:
    """Round to 6 significant digits (what the manifest shows is what is used)."""
    return float(f"{float(x):.6g}")


class _Draw:
    """Uniform draws from one named stream of a sequence seed."""

    def __init__(self, seed: int, knob: str) -> None:
        self.rng = stream_rng(seed, f"batch.{knob}")

    def uniform(self, bounds: tuple[float, float]) -> float:
        return _r(self.rng.uniform(bounds[0], bounds[1])) if bounds[1] > bounds[0] else _r(bounds[0])

    def integer(self, bounds: tuple[int, int]) -> int:
        return int(self.rng.integers(bounds[0], bounds[1] + 1))

    def choice(self, options: list) -> Any:
        return options[int(self.rng.integers(len(options)))]

    def sign(self) -> float:
        return 1.0 if self.rng.random() < 0.5 else -1.0


def plan_sequence(spec: BatchSpec, base: Scenario, index: int) -> SequencePlan:
    """The plan of sequence `index` of `spec` on the base scenario `base` (deterministic)."""
    seed = spec.base_seed + index
    duration = float(spec.duration_s if spec.duration_s is not None else base.duration_s)
    data = base.model_dump(mode="json")
    data["name"] = f"{spec.name}-{index:05d}"[:64]
    data["seed"] = seed
    data["duration_s"] = duration
    v: Variation = spec.variation
    knobs: dict[str, Any] = {}
    scene = {"layout_seed": base.scene.seed, "texture_seed": base.scene.seed}
    effect_params: dict[str, float] = {}

    if v.time_of_day is not None:
        from skytwin.batch.sun import lighting_for_elevation, sun_position

        d = _Draw(seed, "time_of_day")
        hour, day = d.uniform(v.time_of_day.hour), d.integer(v.time_of_day.day_of_year)
        azimuth, elevation = sun_position(base.origin.latitude, day, hour)
        elevation = max(elevation, v.time_of_day.min_elevation_deg)
        azimuth, elevation = _r(azimuth), _r(elevation)
        lighting = lighting_for_elevation(elevation)
        scene.update(sun_azimuth_deg=azimuth, sun_elevation_deg=elevation,
                     lighting={"sun_rgb": [_r(c) for c in lighting.sun_rgb], "sun_weight": _r(lighting.sun_weight),
                               "sky_rgb": [_r(c) for c in lighting.sky_rgb], "sky_weight": _r(lighting.sky_weight)})
        knobs["time_of_day"] = {"solar_hour": hour, "day_of_year": day, "sun_azimuth_deg": azimuth,
                                "sun_elevation_deg": elevation}
    if v.layout is not None:
        d = _Draw(seed, "layout")
        scene.update(layout_seed=d.integer(v.layout.seed), scattered_trees=d.integer(v.layout.scattered_trees),
                     infield_cones=d.integer(v.layout.infield_cones))
        data["scene"]["seed"] = scene["layout_seed"]
        knobs["layout"] = {k: scene[k] for k in ("layout_seed", "scattered_trees", "infield_cones")}
    if v.appearance is not None:
        d = _Draw(seed, "appearance")
        scene["texture_seed"] = int(d.choice(v.appearance.texture_seeds))
        tint = {}
        for material in TINT_MATERIALS:
            gain = 1.0 + d.uniform((-v.appearance.brightness, v.appearance.brightness))
            tint[material] = tuple(_r(gain * (1.0 + d.uniform((-v.appearance.tint, v.appearance.tint))))
                                   for _ in range(3))
        scene["tint"] = tint
        knobs["appearance"] = {"texture_seed": scene["texture_seed"]}
    if v.wind is not None:
        d = _Draw(seed, "wind")
        speed, direction, gust = d.uniform(v.wind.mean_speed_m_s), d.uniform((0.0, 360.0)), d.uniform(v.wind.gust_scale)
        wind = data["wind"]
        wind.update(enabled=True, mean_speed_m_s=[speed, speed], direction_deg=direction,
                    gust_sigma_horizontal_m_s=_r(wind["gust_sigma_horizontal_m_s"] * gust),
                    gust_sigma_vertical_m_s=_r(wind["gust_sigma_vertical_m_s"] * gust))
        knobs["wind"] = {"mean_speed_m_s": speed, "direction_deg": direction, "gust_scale": gust}
    if v.vehicle is not None:
        d = _Draw(seed, "vehicle")
        scale = d.uniform(v.vehicle.error_scale)
        errors = data["vehicle"]["parameter_errors"]
        for key in PARAMETER_ERROR_FIELDS:
            errors[key] = _r(min(MAX_PARAMETER_SIGMA, errors[key] * scale))
        knobs["vehicle"] = {"error_scale": scale}
    if v.gps is not None:
        knobs["gps"] = _vary_gps(data["gps"], v, _Draw(seed, "gps"), duration)
    if v.imu is not None:
        d = _Draw(seed, "imu")
        grade = d.choice(v.imu.grades)
        data["imu"].update(IMU_GRADES[grade])
        knobs["imu"] = {"grade": grade}
    if v.camera is not None:
        d = _Draw(seed, "camera")
        c = v.camera
        ev = d.uniform(c.exposure_bias_ev)
        effect_params = {"target_mean": _r(DEFAULT_TARGET_MEAN * 2.0**ev),
                         "max_exposure_s": d.uniform(c.max_exposure_s),
                         "read_noise_e": d.uniform(c.read_noise_e), "full_well_e": d.uniform(c.full_well_e)}
        rolling = bool(d.rng.random() < c.rolling_shutter_probability)
        if rolling:
            from skytwin.render.effects import DEFAULT_EFFECTS

            effects = list(data["camera"]["effects"] or DEFAULT_EFFECTS)
            data["camera"]["effects"] = effects + ([] if "rolling_shutter" in effects else ["rolling_shutter"])
        knobs["camera"] = {"exposure_bias_ev": ev, **effect_params, "rolling_shutter": rolling}
    if v.trajectory is not None:
        d = _Draw(seed, "trajectory")
        t = v.trajectory
        kind, speed = d.choice(t.kinds), d.uniform(t.speed_m_s)
        low = d.uniform(t.altitude_low_m)
        high = _r(low + d.uniform(t.altitude_swing_m))
        data["trajectory"].update(kind=kind, speed_m_s=speed, altitude_m=[low, high])
        knobs["trajectory"] = {"kind": kind, "speed_m_s": speed, "altitude_m": [low, high]}

    name = sequence_name(index)
    scenario = validate(Scenario, data, f"batch {spec.name!r} sequence {name} (seed {seed}) scenario")
    return validate(SequencePlan, {"name": name, "index": index, "seed": seed, "duration_s": duration,
                                   "camera": spec.camera, "scenario": scenario, "scene": scene,
                                   "effect_params": effect_params, "knobs": knobs},
                    f"batch {spec.name!r} sequence {name}")


def _vary_gps(gps: dict, v: Variation, d: _Draw, duration: float) -> dict[str, Any]:
    """Receiver quality and a fault pattern placed inside [0, duration) (mutates `gps`); returns the knobs."""
    g = v.gps
    horizontal = d.uniform(g.horizontal_sigma_m)
    vertical = _r(horizontal * d.uniform(g.vertical_ratio))
    satellites = d.integer(g.num_satellites)
    pattern = d.choice(g.faults)
    gps.update(horizontal_sigma_m=horizontal, vertical_sigma_m=vertical, num_satellites=satellites, faults=[],
               outages=[])

    def window(lo: float, hi: float) -> tuple[float, float]:
        """A window of `fault_fraction` of the duration inside [lo, hi)·duration [s]."""
        length = min(d.uniform(g.fault_fraction), hi - lo) * duration
        start = _r(lo * duration + d.rng.uniform(0.0, max((hi - lo) * duration - length, 0.0)))
        return start, _r(start + length)

    faults: list[dict[str, Any]] = []
    if pattern in ("ramp", "ramp_step"):
        t0, t1 = window(0.0, 0.5 if pattern == "ramp_step" else 1.0)
        faults.append({"kind": "ramp", "axis": d.choice(["east", "north", "up"]), "t_start_s": t0, "t_end_s": t1,
                       "magnitude": _r(d.sign() * d.uniform(g.ramp_m_s))})
    if pattern in ("step", "ramp_step"):
        t0, t1 = window(0.5 if pattern == "ramp_step" else 0.0, 1.0)
        faults.append({"kind": "step", "axis": d.choice(["east", "north", "up"]), "t_start_s": t0, "t_end_s": t1,
                       "magnitude": _r(d.sign() * d.uniform(g.step_m))})
    if pattern == "outage":
        t0, t1 = window(0.0, 1.0)
        gps["outages"] = [{"t_start_s": t0, "t_end_s": t1}]
    gps["faults"] = faults
    return {"horizontal_sigma_m": horizontal, "vertical_sigma_m": vertical, "num_satellites": satellites,
            "faults": pattern, "windows": [[f["t_start_s"], f["t_end_s"]] for f in faults] + [
                [w["t_start_s"], w["t_end_s"]] for w in gps["outages"]]}


def build_variant_playground(scene: SceneVariant):
    """The `skytwin.scene.playground.Playground` of a scene variant (sun, layout, textures, light, tint)."""
    from skytwin.scene.layout import generate_layout
    from skytwin.scene.lighting import Lighting
    from skytwin.scene.playground import build_playground

    layout = generate_layout(scene.layout_seed, scene.sun_azimuth_deg, scene.sun_elevation_deg,
                             scattered_trees=scene.scattered_trees, infield_cones=scene.infield_cones)
    lighting = None
    if scene.lighting is not None:
        lighting = Lighting(sun_rgb=tuple(scene.lighting["sun_rgb"]), sun_weight=scene.lighting["sun_weight"],
                            sky_rgb=tuple(scene.lighting["sky_rgb"]), sky_weight=scene.lighting["sky_weight"])
    return build_playground(scene.texture_seed, layout=layout, lighting=lighting, tint=scene.tint)


def effect_params_of(plan: SequencePlan):
    """The camera's `EffectParams` for a plan (None = the defaults)."""
    if not plan.effect_params:
        return None
    from skytwin.render.effects import EffectParams

    return EffectParams(**plan.effect_params)

