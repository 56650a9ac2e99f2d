"""Scenario schema: one YAML file describes a whole run (sensors, trajectory, vehicle errors, wind).

Every section is a `StrictModel` (unknown keys rejected, frozen); `load_scenario` validates a YAML
file and raises `ConfigError` naming the field path and the bad value. Units are in the field names
(`_s`, `_m`, `_hz`, `_deg`, ...); world vectors are ENU (x east, y north, z up), body vectors FLU.

Sensor defaults and their sources:
- IMU, MPU-6000-class (docs/DESIGN.md reference numbers, continuous time): gyro white noise 8.73e-5
  rad/s/√Hz (0.30 deg/√h), bias instability 4.6 deg/h = 2.23e-5 rad/s with correlation time 500 s;
  accel white noise 2.35e-3 m/s²/√Hz, bias instability 36 µg = 3.53e-4 m/s² with τ 800 s. Full scale
  ±2000 deg/s and ±16 g (InvenSense MPU-6000 product specification rev. 3.4, §6.1–6.2).
- GPS, u-blox NEO-M8N (u-blox NEO-M8 data sheet UBX-15031086, "Horizontal position accuracy
  2.5 m CEP" GPS+GLONASS, 2.0 m CEP with SBAS). For a circular Gaussian error CEP = 1.1774 σ per
  axis, so 2.5 m CEP is σ ≈ 2.12 m per horizontal axis. The data sheet gives no vertical figure;
  GNSS vertical error is typically 1.5–2× horizontal (VDOP > HDOP), so vertical σ defaults to
  1.7× horizontal. Most of a single-frequency receiver's error is slowly varying (ionosphere,
  ephemeris, multipath), so 90 % of the variance is a Gauss–Markov bias with τ = 60 s and 10 % is white.
- Magnetometer: field of the default origin (Zürich, 47.3769 N 8.5417 E) from the NOAA WMM2025
  calculator, rounded: declination +3.4°, inclination 63.6°, total intensity 48.2 µT. Noise 0.3 µT
  (IST8310-class, 0.3 µT RMS). Hard iron is a fixed body-frame offset.
- Barometer, MS5611-class (TE MS5611-01BA03 data sheet: 0.012 mbar = 1.2 Pa RMS at OSR 4096):
  white 1.2 Pa, drift a Gauss–Markov of 15 Pa (≈ 1.2 m) with τ 300 s.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from skytwin.core.config import StrictModel, load_yaml, resolve_shipped, shipped_names, validate
from skytwin.core.errors import ConfigError
from skytwin.core.seeding import stream_rng

Vec3 = tuple[float, float, float]
Axis = Literal["east", "north", "up"]
PHYSICS_RATE_HZ = 800.0  # docs/DESIGN.md: physics step 1.25 ms; every sensor rate must divide it
_AXIS_ALIASES = {"x": "east", "e": "east", "y": "north", "n": "north", "z": "up", "u": "up"}


def _on_physics_steps(rate: float) -> float:
    steps = PHYSICS_RATE_HZ / rate
    if abs(steps - round(steps)) > 1e-9:
        raise ValueError(f"{rate:g} Hz must divide the {PHYSICS_RATE_HZ:g} Hz physics rate (samples land on steps)")
    return rate


class Origin(StrictModel):
    """Geodetic reference of the world ENU frame (WGS-84): degrees and metres above the ellipsoid."""

    latitude: float = Field(47.3769, ge=-90.0, le=90.0)
    longitude: float = Field(8.5417, ge=-180.0, le=180.0)
    altitude: float = Field(408.0, ge=-500.0, le=9000.0)


class ImuConfig(StrictModel):
    """IMU error model, continuous-time units (Kalibr/IEEE conventions). Body = IMU frame (T_BS = I)."""

    rate_hz: Literal[100, 200, 400] = 100
    gyro_noise_density: float = Field(8.73e-5, ge=0.0)  # rad/s/√Hz
    gyro_bias_instability: float = Field(2.23e-5, ge=0.0)  # rad/s (4.6 deg/h), Allan-floor definition
    gyro_bias_tau_s: float = Field(500.0, gt=0.0)  # s, Gauss–Markov correlation time
    gyro_random_walk: float = Field(0.0, ge=0.0)  # rad/s²/√Hz, extra pure rate random walk
    accel_noise_density: float = Field(2.35e-3, ge=0.0)  # m/s²/√Hz
    accel_bias_instability: float = Field(3.53e-4, ge=0.0)  # m/s² (36 µg)
    accel_bias_tau_s: float = Field(800.0, gt=0.0)  # s
    accel_random_walk: float = Field(0.0, ge=0.0)  # m/s³/√Hz
    gyro_saturation_rad_s: float = Field(34.9, gt=0.0)  # ±2000 deg/s
    accel_saturation_m_s2: float = Field(156.9, gt=0.0)  # ±16 g
    gyro_scale_factor: Vec3 = (0.0, 0.0, 0.0)  # fractional scale error per axis
    accel_scale_factor: Vec3 = (0.0, 0.0, 0.0)
    gyro_misalignment_rad: Vec3 = (0.0, 0.0, 0.0)  # small rotation vector, sensor axes vs body
    accel_misalignment_rad: Vec3 = (0.0, 0.0, 0.0)


class Window(StrictModel):
    """A time window [t_start_s, t_end_s) in scenario time."""

    t_start_s: float = Field(ge=0.0, allow_inf_nan=False)
    t_end_s: float = Field(allow_inf_nan=False)

    @model_validator(mode="after")
    def _ordered(self) -> Window:
        if not self.t_end_s > self.t_start_s:
            raise ValueError(f"t_end_s ({self.t_end_s}) must be after t_start_s ({self.t_start_s})")
        return self

    def contains(self, t: float) -> bool:
        return self.t_start_s <= t < self.t_end_s


class GpsFaultConfig(Window):
    """An injected GPS position fault (evaluation truth; not reflected in eph/epv).

    `ramp`: offset = magnitude·(t − t_start) along `axis`, magnitude in m/s.
    `step`: offset = magnitude along `axis`, magnitude in m. Both active for t_start ≤ t < t_end.
    """

    kind: Literal["ramp", "step"]
    axis: Axis
    magnitude: float = Field(allow_inf_nan=False)

    @field_validator("axis", mode="before")
    @classmethod
    def _alias(cls, value: Any) -> Any:
        return _AXIS_ALIASES.get(value, value) if isinstance(value, str) else value

    def offset_enu(self, t: float) -> np.ndarray:
        """The fault's ENU position offset [m] at time t (zero outside its window)."""
        out = np.zeros(3)
        if self.contains(t):
            value = self.magnitude * (t - self.t_start_s) if self.kind == "ramp" else self.magnitude
            out[("east", "north", "up").index(self.axis)] = value
        return out


class CameraFaultConfig(Window):
    """An injected camera fault over [t_start_s, t_end_s) of true exposure time (evaluation truth, written to
    `mav0/cam0/faults.csv`; the estimators are not told). `magnitude` ∈ (0, 1] is its strength:

    - `blackout`: the image darkens to (1 − magnitude) of its brightness (a covered lens at 1);
    - `overexposed` / `underexposed`: the exposure is off by a factor 1 + 7·magnitude (3 stops at 1), up
      or down, with the sensor's clipping and quantisation;
    - `featureless`: the scene's texture is washed out (blended towards a heavy blur: fog, a smeared lens).

    Depth (the D435's IR stereo pair) is not affected.
    """

    kind: Literal["blackout", "overexposed", "underexposed", "featureless"]
    magnitude: float = Field(1.0, gt=0.0, le=1.0)


class GpsConfig(StrictModel):
    """GNSS receiver model (u-blox NEO-M8N class by default; see the module docstring)."""

    rate_hz: float = Field(1.0, gt=0.0, le=20.0)
    _rate = field_validator("rate_hz")(classmethod(lambda cls, v: _on_physics_steps(v)))
    latency_s: float = Field(0.1, ge=0.0, le=2.0)  # delivery delay after the fix's time of validity
    horizontal_sigma_m: float = Field(2.12, gt=0.0)  # 1-σ per horizontal axis in open sky (2.5 m CEP)
    vertical_sigma_m: float = Field(3.6, gt=0.0)  # 1-σ vertical in open sky
    white_fraction: float = Field(0.1, ge=0.0, le=1.0)  # share of the variance that is white
    bias_tau_s: float = Field(60.0, gt=0.0)  # Gauss–Markov correlation time of the slow error
    #: reported eph/epv ÷ the true 1-σ: 1 for a receiver that knows its error; 0.5 one whose errors are twice
    #: what it says (an estimator-mismatch experiment)
    reported_sigma_scale: float = Field(1.0, gt=0.0, le=10.0)
    num_satellites: int = Field(14, ge=4, le=40)  # satellites above the elevation mask in open sky
    elevation_mask_deg: float = Field(10.0, ge=0.0, le=45.0)
    min_sats_3d: int = Field(4, ge=4)
    outages: list[Window] = Field(default_factory=list)
    faults: list[GpsFaultConfig] = Field(default_factory=list)


class MagConfig(StrictModel):
    """Magnetometer: a fixed local field (declination east-positive, inclination down-positive)."""

    rate_hz: float = Field(50.0, gt=0.0, le=400.0)
    _rate = field_validator("rate_hz")(classmethod(lambda cls, v: _on_physics_steps(v)))
    declination_deg: float = Field(3.4, ge=-180.0, le=180.0)
    inclination_deg: float = Field(63.6, ge=-90.0, le=90.0)
    intensity_uT: float = Field(48.2, gt=0.0, le=100.0)
    noise_uT: float = Field(0.3, ge=0.0)  # white, 1-σ per axis
    hard_iron_uT: Vec3 = (2.0, -1.5, 0.8)  # body FLU offset


class BaroConfig(StrictModel):
    """Barometer: ISA static pressure plus white noise and a Gauss–Markov drift."""

    rate_hz: float = Field(50.0, gt=0.0, le=400.0)
    _rate = field_validator("rate_hz")(classmethod(lambda cls, v: _on_physics_steps(v)))
    noise_pa: float = Field(1.2, ge=0.0)
    drift_sigma_pa: float = Field(15.0, ge=0.0)
    drift_tau_s: float = Field(300.0, gt=0.0)
    temperature_c: float = Field(15.0, ge=-60.0, le=60.0)  # reported sensor temperature


class CameraConfig(StrictModel):
    """RGB-D camera (RealSense D435 colour 640×480 by default), mounted forward and pitched down.

    `intrinsics` [fx, fy, cx, cy] in pixels; None = D435 factory values scaled to `resolution`.
    `effects` are the renderer's effect names (None = its default set).
    """

    enabled: bool = True
    rate_hz: float = Field(20.0, gt=0.0, le=90.0)
    _rate = field_validator("rate_hz")(classmethod(lambda cls, v: _on_physics_steps(v)))
    resolution: tuple[int, int] = (640, 480)
    intrinsics: tuple[float, float, float, float] | None = None
    pitch_down_deg: float = Field(45.0, ge=-90.0, le=90.0)
    translation_body_m: Vec3 = (0.10, 0.0, 0.0)
    effects: list[str] | None = None

    @field_validator("intrinsics")
    @classmethod
    def _focal(cls, value):
        if value is not None and not (value[0] > 0 and value[1] > 0):
            raise ValueError(f"focal lengths fx, fy must be positive, got {list(value[:2])}")
        return value

    @field_validator("resolution")
    @classmethod
    def _resolution(cls, value: tuple[int, int]) -> tuple[int, int]:
        if not (16 <= value[0] <= 8192 and 16 <= value[1] <= 8192):
            raise ValueError(f"resolution must be within 16..8192 px, got {list(value)}")
        return value


class CalibrationConfig(StrictModel):
    """How the rig's true calibration differs from what a calibration tool reported (`sensor.yaml`).

    The written values are the scenario's (the camera intrinsics and mount, the IMU's scale factor and
    misalignment, the datasheet noise below); the true ones, which the renderer and the simulator use, are
    drawn once per seed (stream "calibration") with these 1-σ of written − true. `calibration: perfect`
    writes exactly what was simulated (the old behaviour).

    Time (Kalibr's convention, t_imu = t_cam + timeshift_cam_imu): the camera stamps each frame
    `time_offset_s` (uniform in [low, high], fixed per seed) after its true exposure time, plus a white
    per-frame jitter of σ `timestamp_jitter_s`; the true shift is therefore negative. `written_timeshift`
    `zero` writes 0 (an uncalibrated rig), `estimate` writes the truth plus N(0, `timeshift_estimate_sigma_s`).

    Explicit true values (`true_*`) replace the draws, for experiments that need one exact error.
    Defaults: fx/fy 0.3 %, cx/cy 1.5 px, camera–IMU rotation 0.5° and translation 5 mm per axis, IMU scale
    0.5 % and misalignment 0.1° per axis (typical of a Kalibr camera–IMU calibration of a MEMS rig).
    The datasheet noise is the InvenSense MPU-6000 product specification rev. 3.4 §6.1–6.2: rate noise
    spectral density 0.005 deg/s/√Hz, accelerometer 400 µg/√Hz; it gives no bias figures, so the random
    walks are the generic MEMS values a user would pick (Kalibr's wiki starting point, inflated).
    """

    perfect: bool = False
    focal_sigma_fraction: float = Field(0.003, ge=0.0, le=0.1)
    principal_point_sigma_px: float = Field(1.5, ge=0.0, le=50.0)
    extrinsic_rotation_sigma_deg: float = Field(0.5, ge=0.0, le=10.0)
    extrinsic_translation_sigma_m: float = Field(0.005, ge=0.0, le=0.1)
    imu_scale_sigma_fraction: float = Field(0.005, ge=0.0, le=0.1)
    imu_misalignment_sigma_deg: float = Field(0.1, ge=0.0, le=5.0)
    time_offset_s: tuple[float, float] = (0.003, 0.008)
    written_timeshift: Literal["zero", "estimate"] = "zero"
    timeshift_estimate_sigma_s: float = Field(0.0005, ge=0.0, le=0.1)
    timestamp_jitter_s: float = Field(0.0005, ge=0.0, le=0.01)
    gyroscope_noise_density: float = Field(8.73e-5, gt=0.0)  # rad/s/√Hz, datasheet (written)
    gyroscope_random_walk: float = Field(4.0e-6, gt=0.0)  # rad/s²/√Hz (written)
    accelerometer_noise_density: float = Field(3.92e-3, gt=0.0)  # m/s²/√Hz, datasheet (written)
    accelerometer_random_walk: float = Field(4.0e-5, gt=0.0)  # m/s³/√Hz (written)
    #: 1-σ of written − true Brown–Conrady coefficients k1 k2 p1 p2 k3 (with the lens distortion on)
    distortion_sigma: tuple[float, float, float, float, float] = (0.003, 0.006, 0.0003, 0.0003, 0.006)
    true_intrinsics: tuple[float, float, float, float] | None = None  # [fx, fy, cx, cy] px
    true_R_body_camera: tuple[Vec3, Vec3, Vec3] | None = None  # 3×3 rotation, optical → body FLU
    true_translation_body_m: Vec3 | None = None
    true_timeshift_cam_imu_s: float | None = None

    @model_validator(mode="before")
    @classmethod
    def _keyword(cls, value: Any) -> Any:
        if value == "perfect":
            return {"perfect": True}
        if isinstance(value, str):
            raise ValueError(f"calibration must be 'perfect' or a mapping, got {value!r}")
        return value

    @field_validator("time_offset_s")
    @classmethod
    def _offset_range(cls, value: tuple[float, float]) -> tuple[float, float]:
        if not -0.5 <= value[0] <= value[1] <= 0.5:
            raise ValueError(f"time_offset_s must be [low, high] with -0.5 <= low <= high <= 0.5 s, got {list(value)}")
        return value

    @field_validator("true_timeshift_cam_imu_s")
    @classmethod
    def _shift(cls, value: float | None) -> float | None:
        if value is not None and not abs(value) <= 0.5:
            raise ValueError(f"a camera–IMU time offset must be within ±0.5 s, got {value}")
        return value

    @field_validator("true_intrinsics")
    @classmethod
    def _focal(cls, value):
        if value is not None and not (value[0] > 0 and value[1] > 0):
            raise ValueError(f"focal lengths fx, fy must be positive, got {list(value[:2])}")
        return value

    @field_validator("true_R_body_camera")
    @classmethod
    def _rotation(cls, value):
        if value is not None:
            R = np.asarray(value, dtype=float)
            error = float(np.abs(R @ R.T - np.eye(3)).max())
            if not np.isfinite(R).all() or error > 1e-6 or np.linalg.det(R) < 0:
                raise ValueError(f"not a rotation (|R·Rᵀ−I|max = {error:.2e}, det = {np.linalg.det(R):.4f})")
        return value


class TrajectoryConfig(StrictModel):
    """The mission the controller flies (world ENU, origin at the centre of the playground's pitch), built
    from `skytwin.vehicle.patterns`: take off from the ground, fly the pattern(s), come back and land.

    kind: `laps_figure8` (`laps` of a running-track loop, then `laps` figure-eights), `laps`, `figure8`,
    `hover` (at `altitude_m[1]` over `center_m` for the whole scenario), `aggressive` (tight
    figure-eights needing `tilt_deg` at `speed_m_s`), `lawnmower` (a survey of `lawnmower_size_m`).
    Heights swing once per lap between `altitude_m` = (low, high) above the ground.
    `yaw_deg`: None faces along the path; a number holds that ENU yaw on the patterns.
    """

    kind: Literal["laps_figure8", "laps", "figure8", "hover", "aggressive", "lawnmower"] = "laps_figure8"
    altitude_m: tuple[float, float] = (3.0, 8.0)
    speed_m_s: float = Field(3.0, gt=0.0, le=15.0)
    laps: float = Field(1.0, gt=0.0, le=100.0)
    center_m: tuple[float, float] = (0.0, 0.0)
    track_straight_m: float = Field(30.0, gt=0.0, le=200.0)  # loop: two straights along east ...
    track_radius_m: float = Field(10.0, gt=0.0, le=100.0)  # ... joined by semicircles of this radius
    figure8_half_size_m: tuple[float, float] = (20.0, 12.0)  # half length (east) × half width (north)
    lawnmower_size_m: tuple[float, float] = (60.0, 40.0)
    tilt_deg: float = Field(30.0, gt=0.0, lt=60.0)  # aggressive only
    max_accel_m_s2: float = Field(1.5, gt=0.0, le=30.0)
    yaw_deg: float | None = None

    @field_validator("altitude_m")
    @classmethod
    def _altitude(cls, value: tuple[float, float]) -> tuple[float, float]:
        if not 0.0 < value[0] <= value[1] <= 500.0:
            raise ValueError(f"altitude_m must be (low, high) with 0 < low <= high <= 500, got {list(value)}")
        return value


class ParameterErrorConfig(StrictModel):
    """Relative 1-σ of each true parameter error of the simulated vehicle (0.03 = 3 %), drawn once per
    seed; the drawn values go to truth/params.yaml and the twin does not know them. The vehicle package
    uses this struct as its `ParameterErrorOptions`.

    Draws are normal, truncated at ±3σ, and pushed out to at least `min_fraction_of_sigma`·σ in
    magnitude so that no parameter is accidentally exact in a scenario with a twin.
    """

    mass: float = Field(0.03, ge=0.0, le=0.3)
    inertia: float = Field(0.05, ge=0.0, le=0.3)
    thrust_coefficient: float = Field(0.03, ge=0.0, le=0.3)
    power_coefficient: float = Field(0.05, ge=0.0, le=0.3)
    drag_coefficient: float = Field(0.10, ge=0.0, le=0.3)
    motor_time_constant: float = Field(0.10, ge=0.0, le=0.3)
    min_fraction_of_sigma: float = Field(0.25, ge=0.0, le=1.0)

    def sigma_for(self, name: str) -> float:
        """σ of parameter `name` (the three inertia axes share `inertia`)."""
        return getattr(self, "inertia" if name.startswith("inertia_") else name)


class VehicleConfig(StrictModel):
    """The simulated vehicle: the nominal parameter set's name (assets/vehicle/NAME.yaml) and its errors."""

    params: str = "airsim_quad"
    parameter_errors: ParameterErrorConfig = Field(default_factory=ParameterErrorConfig)


class WindConfig(StrictModel):
    """Wind in world ENU (the vehicle package uses this struct as its `WindOptions`).

    The constant mean speed [m/s] is drawn per seed uniformly in `mean_speed_m_s` = [low, high], towards
    `direction_deg` (ENU, 0 = east, CCW; None = drawn). Gusts are first-order Gauss–Markov (Dryden
    shape) with σ per axis [m/s] and τ = length / reference airspeed. The honesty rules want it on.
    """

    enabled: bool = True
    mean_speed_m_s: tuple[float, float] = (1.0, 4.0)
    direction_deg: float | None = None
    gust_sigma_horizontal_m_s: float = Field(0.8, ge=0.0)
    gust_sigma_vertical_m_s: float = Field(0.3, ge=0.0)
    gust_length_horizontal_m: float = Field(36.0, gt=0.0)
    gust_length_vertical_m: float = Field(5.0, gt=0.0)
    reference_airspeed_m_s: float = Field(5.0, gt=0.0)

    @field_validator("mean_speed_m_s")
    @classmethod
    def _range(cls, value: tuple[float, float]) -> tuple[float, float]:
        if not 0.0 <= value[0] <= value[1] <= 40.0:
            raise ValueError(f"mean_speed_m_s must be [low, high] with 0 <= low <= high <= 40, got {list(value)}")
        return value


class SceneConfig(StrictModel):
    """Which playground to build (the scene package interprets the name) and its layout seed (the same
    playground for every scenario seed unless set)."""

    name: Literal["playground"] = "playground"
    seed: int = Field(0, ge=0)
    gps_blocking: bool = True  # buildings and stands hide GPS satellites


class Scenario(StrictModel):
    """A whole run. t = 0 is the scenario start; `duration_s` is its length."""

    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    seed: int = Field(0, ge=0, le=2**63 - 1)
    duration_s: float = Field(120.0, gt=0.0, le=86400.0)
    origin: Origin = Field(default_factory=Origin)
    scene: SceneConfig = Field(default_factory=SceneConfig)
    imu: ImuConfig = Field(default_factory=ImuConfig)
    gps: GpsConfig = Field(default_factory=GpsConfig)
    mag: MagConfig = Field(default_factory=MagConfig)
    baro: BaroConfig = Field(default_factory=BaroConfig)
    camera: CameraConfig = Field(default_factory=CameraConfig)
    trajectory: TrajectoryConfig = Field(default_factory=TrajectoryConfig)
    vehicle: VehicleConfig = Field(default_factory=VehicleConfig)
    wind: WindConfig = Field(default_factory=WindConfig)
    calibration: CalibrationConfig = Field(default_factory=CalibrationConfig)
    camera_faults: list[CameraFaultConfig] = Field(default_factory=list)
    #: `on`: the sensors' realism (optics, vibration, GPS quality) at its defaults; `off`: the older, idealised
    #: sensors. `calibration: perfect` with `sensor_realism: off` reproduces the older datasets byte for byte.
    sensor_realism: Literal["on", "off"] = "on"
    #: the twin EKF's Q, R, gating and drift-detector parameters (`skytwin.core.twin_ekf_options.TwinEkfOptions`
    #: fields, over the closed loop's defaults); checked by `skytwin run` before it flies
    twin_ekf: dict[str, Any] = Field(default_factory=dict)
    #: the other estimators' options over the closed loop's defaults, checked by `skytwin run` before it flies
    #: (the core imports no estimator): `vio` (`skytwin.vio.options.VioConfig` fields, one level merged, e.g.
    #: `{calibration: {time_offset: true}}`), `pose_graph` (`skytwin.fusion.options.PoseGraphOptions`, both
    #: graphs) and `gps_imu` (`skytwin.fusion.options.GpsImuOptions`)
    vio: dict[str, Any] = Field(default_factory=dict)
    pose_graph: dict[str, Any] = Field(default_factory=dict)
    gps_imu: dict[str, Any] = Field(default_factory=dict)
    #: the twin's `skytwin.twin.predictor.TwinPredictorOptions` fields (e.g. `{trim_to_attitude: true}`), for the
    #: twin `skytwin run` starts; checked by `skytwin run` before it flies
    twin: dict[str, Any] = Field(default_factory=dict)

    @field_validator("sensor_realism", mode="before")
    @classmethod
    def _yaml_boolean(cls, value: Any) -> Any:
        """YAML 1.1 reads a bare on/off as a boolean."""
        return {True: "on", False: "off"}.get(value, value) if isinstance(value, bool) else value

    @field_validator("twin_ekf")
    @classmethod
    def _twin_ekf_fields(cls, value: dict[str, Any]) -> dict[str, Any]:
        """The same TwinEkfOptions check for every verb (generate, run, batch), not only where the EKF runs."""
        from pydantic import ValidationError

        from skytwin.core.twin_ekf_options import TwinEkfOptions

        try:
            TwinEkfOptions.model_validate(value)
        except ValidationError as error:
            problems = "; ".join(f"twin_ekf.{'.'.join(str(p) for p in item['loc'])}: {item['msg']} "
                                 f"(got {item.get('input')!r})" for item in error.errors())
            raise ValueError(problems) from None
        return value

    @property
    def legacy(self) -> bool:
        """Perfect calibration and idealised sensors: the older data, with no new truth files."""
        return self.calibration.perfect and self.sensor_realism == "off"

    def truth_dump(self) -> dict[str, Any]:
        """The scenario as truth/scenario.yaml holds it: sections at their older values are left out (so
        older data stays byte-identical), and `scenario_from_truth` puts them back."""
        data = self.model_dump(mode="json")
        if self.calibration.perfect and self.calibration == CalibrationConfig(perfect=True):
            data.pop("calibration")
        if self.sensor_realism == "off":
            data.pop("sensor_realism")
        if not self.camera_faults:
            data.pop("camera_faults")
        for section in ESTIMATOR_SECTIONS:
            if not data[section]:
                data.pop(section)
        return data

    def rng(self, stream: str) -> np.random.Generator:
        """The Generator of one named stream, seeded from this scenario's seed."""
        return stream_rng(self.seed, stream)

    def with_overrides(self, duration_s: float | None = None, seed: int | None = None) -> Scenario:
        """A copy with a new duration (truncation: events keep their absolute times) and/or seed."""
        data = self.model_dump()
        if duration_s is not None:
            data["duration_s"] = duration_s
        if seed is not None:
            data["seed"] = seed
        return validate(Scenario, data, f"scenario {self.name!r} overrides")


#: the estimator option sections `Scenario` carries for `skytwin run` (besides `twin_ekf`)
ESTIMATOR_SECTIONS = ("vio", "pose_graph", "gps_imu", "twin")
#: what a truth/scenario.yaml without these keys meant when it was written (before they existed)
_TRUTH_ABSENT: dict[str, Any] = {"calibration": "perfect", "sensor_realism": "off", "camera_faults": [],
                                 "vio": {}, "pose_graph": {}, "gps_imu": {}, "twin": {}}
#: top-level keys a truth/scenario.yaml may lack (`Scenario.truth_dump` leaves them out at their older values)
TRUTH_OPTIONAL = tuple(_TRUTH_ABSENT)


def scenario_from_truth(data: dict[str, Any], source: str) -> Scenario:
    """The Scenario of a dataset's truth/scenario.yaml (`Scenario.truth_dump`): absent sections are the older
    behaviour, not today's defaults."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping at the top level, got {type(data).__name__}")
    return validate(Scenario, {**_TRUTH_ABSENT, **data}, source)


def scenario_names() -> list[str]:
    """The scenarios shipped in skytwin.assets/scenarios."""
    return shipped_names("scenarios")


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name (`default`, `paper`, ...) or a YAML file by path."""
    path, shipped = resolve_shipped(name_or_path, "scenarios", "scenario")
    data, source = load_yaml(path), (f"scenario {str(name_or_path)!r}" if shipped else str(path))
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping at the top level, got {type(data).__name__}")
    return validate(Scenario, data, source)
