"""Batch spec: one base scenario, a range or a list of choices per variation knob, a count and a base seed.

Every section is a `StrictModel` (unknown keys rejected); `load_batch_spec` validates a YAML file and
raises `ConfigError` naming the field path and the bad value. A knob section left out (or null) is not
varied: the base scenario's value stands. Ranges are `[low, high]`, drawn uniformly, inclusive; integer
ranges draw integers. Units are in the field names.

Sequence `i` (0-based) gets the scenario seed `base_seed + i`, and everything about it is drawn from
that seed alone, so growing `count` later adds sequences without changing the existing ones.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import AfterValidator, Field

from skytwin.core.config import StrictModel, load_yaml, resolve_shipped, shipped_names, validate
from skytwin.core.errors import ConfigError


def _ordered(value: tuple) -> tuple:
    if not value[0] <= value[1]:
        raise ValueError(f"range must be [low, high] with low <= high, got {list(value)}")
    return value


def _within(low: float | None, high: float | None):
    """Validator: both ends of a range inside [low, high] (None = unbounded)."""

    def check(value: tuple) -> tuple:
        if (low is not None and value[0] < low) or (high is not None and value[1] > high):
            raise ValueError(f"range must lie within [{low}, {high}], got {list(value)}")
        return value

    return AfterValidator(check)


#: a closed interval [low, high] of floats, drawn uniformly
Range = Annotated[tuple[float, float], AfterValidator(_ordered)]
#: a closed interval [low, high] of integers, drawn uniformly
IntRange = Annotated[tuple[int, int], AfterValidator(_ordered)]
PositiveRange = Annotated[Range, _within(1e-9, None)]
Probability = Annotated[float, Field(ge=0.0, le=1.0)]
TrajectoryKind = Literal["laps_figure8", "laps", "figure8", "hover", "aggressive", "lawnmower"]
FaultPattern = Literal["none", "ramp", "step", "ramp_step", "outage"]
ImuGrade = Literal["consumer", "tactical"]


class TimeOfDayVariation(StrictModel):
    """Sun position from local solar time and day of year at the scenario's origin latitude; the sun's
    colour and the sky's brightness follow its elevation (skytwin.batch.sun). Baked per variant."""

    hour: Annotated[Range, _within(0.0, 24.0)] = (8.0, 17.0)  # local solar time [h]; 12 = sun due south
    day_of_year: Annotated[IntRange, _within(1, 366)] = (60, 300)  # 1..366
    min_elevation_deg: float = Field(5.0, ge=1.0, le=60.0)  # lower suns are raised to this (no night scenes)


class AppearanceVariation(StrictModel):
    """Texture and colour jitter: a texture seed from `texture_seeds` (each new seed costs ≈ 2.5 s of
    texture generation once, then it is cached), and per-material multipliers on the baked colour:
    brightness ×(1 ± `brightness`) and each channel ×(1 ± `tint`)."""

    texture_seeds: list[Annotated[int, Field(ge=0)]] = Field(default_factory=lambda: [0], min_length=1)
    brightness: float = Field(0.10, ge=0.0, le=0.5)
    tint: float = Field(0.04, ge=0.0, le=0.3)


class LayoutVariation(StrictModel):
    """Object placement: the layout seed moves the trees, benches and cones; counts of the scattered trees
    near the buildings and the cones on the infield are drawn too (the playground's triangle budget caps
    the trees at about 20)."""

    seed: Annotated[IntRange, _within(0, None)] = (0, 999_999)
    scattered_trees: Annotated[IntRange, _within(0, 20)] = (10, 10)
    infield_cones: Annotated[IntRange, _within(0, 40)] = (6, 6)


class WindVariation(StrictModel):
    """Mean wind speed [m/s] (a fixed value per sequence), its direction (drawn uniformly over the
    compass), and a scale on the base scenario's gust σ. Wind stays on (docs/DESIGN.md honesty rules)."""

    mean_speed_m_s: Annotated[Range, _within(0.0, 40.0)] = (0.5, 5.0)
    gust_scale: Annotated[Range, _within(0.0, 10.0)] = (0.5, 1.5)


class VehicleVariation(StrictModel):
    """A scale on the base scenario's parameter-error σs (capped at 0.3 = 30 %); the errors themselves are
    drawn from the sequence seed by `skytwin.vehicle.truth.draw_truth`, as for any scenario."""

    error_scale: Annotated[Range, _within(0.0, 10.0)] = (0.5, 1.5)


class GpsVariation(StrictModel):
    """Receiver quality and fault pattern. Faults are placed inside the sequence's own duration: a window of
    `fault_fraction` of it (start drawn so the window fits), on an axis drawn from east/north/up;
    `ramp_step` puts a ramp in the first half and a step in the second."""

    horizontal_sigma_m: PositiveRange = (1.0, 4.0)  # 1-σ per horizontal axis in open sky
    vertical_ratio: PositiveRange = (1.5, 2.0)  # vertical σ / horizontal σ
    num_satellites: Annotated[IntRange, _within(4, 40)] = (8, 20)
    faults: list[FaultPattern] = Field(default_factory=lambda: ["none", "ramp", "step"], min_length=1)
    fault_fraction: Annotated[Range, _within(0.01, 0.9)] = (0.2, 0.4)
    ramp_m_s: Annotated[Range, _within(0.0, None)] = (0.05, 0.3)  # ramp slope [m/s], sign drawn
    step_m: Annotated[Range, _within(0.0, None)] = (3.0, 15.0)  # step size [m], sign drawn


class ImuVariation(StrictModel):
    """IMU grade, drawn from `grades` (skytwin.batch.variation.IMU_GRADES: consumer = MPU-6000-class,
    tactical = HG4930-class)."""

    grades: list[ImuGrade] = Field(default_factory=lambda: ["consumer", "tactical"], min_length=1)


class CameraVariation(StrictModel):
    """Colour-camera settings: auto-exposure target brightness as an exposure bias [EV] on the default
    target, the longest exposure [s] (longer = more motion blur in dim light), sensor read noise [e⁻] and
    full-well capacity [e⁻] (smaller = more shot noise), and the chance of a rolling shutter."""

    exposure_bias_ev: Annotated[Range, _within(-3.0, 3.0)] = (-0.7, 0.7)
    max_exposure_s: Annotated[Range, _within(0.001, 0.05)] = (0.008, 0.020)
    read_noise_e: Annotated[Range, _within(0.0, 100.0)] = (2.0, 6.0)
    full_well_e: Annotated[Range, _within(100.0, 1e6)] = (3000.0, 6000.0)
    rolling_shutter_probability: Probability = 0.0


class TrajectoryVariation(StrictModel):
    """Trajectory family, cruise speed [m/s] and altitude band: low altitude [m] and the swing above it [m]."""

    kinds: list[TrajectoryKind] = Field(default_factory=lambda: ["laps_figure8", "figure8", "lawnmower"],
                                        min_length=1)
    speed_m_s: Annotated[Range, _within(0.1, 15.0)] = (2.0, 5.0)
    altitude_low_m: Annotated[Range, _within(0.5, 400.0)] = (3.0, 5.0)
    altitude_swing_m: Annotated[Range, _within(0.0, 100.0)] = (0.0, 3.0)


class Variation(StrictModel):
    """Which knobs vary; a section left out keeps the base scenario's value."""

    time_of_day: TimeOfDayVariation | None = None
    appearance: AppearanceVariation | None = None
    layout: LayoutVariation | None = None
    wind: WindVariation | None = None
    vehicle: VehicleVariation | None = None
    gps: GpsVariation | None = None
    imu: ImuVariation | None = None
    camera: CameraVariation | None = None
    trajectory: TrajectoryVariation | None = None


class BatchSpec(StrictModel):
    """A batch of `count` sequences varied from `base_scenario` (a shipped name or a YAML path, relative to
    the spec file). `duration_s` truncates every sequence (None = the base scenario's); `camera` false skips
    rendering. A failed sequence is tried up to `max_attempts` times in one run."""

    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    base_scenario: str = "default"
    count: int = Field(ge=1, le=1_000_000)
    base_seed: int = Field(0, ge=0, le=2**62)
    duration_s: float | None = Field(None, gt=0.0, le=86400.0)
    camera: bool = True
    max_attempts: int = Field(2, ge=1, le=10)
    variation: Variation = Field(default_factory=Variation)


def batch_spec_names() -> list[str]:
    """The batch specs shipped in skytwin.assets/batch."""
    return shipped_names("batch")


def resolve_spec_path(name_or_path: str | Path) -> Path:
    """A YAML path as given, or a shipped batch spec by name (`example`)."""
    return resolve_shipped(name_or_path, "batch", "batch spec")[0]


def load_batch_spec(name_or_path: str | Path) -> tuple[BatchSpec, Path]:
    """Validate a batch spec YAML; returns the spec and the folder its relative paths are relative to."""
    path = resolve_spec_path(name_or_path)
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return validate(BatchSpec, data, str(path)), path.parent.absolute()
