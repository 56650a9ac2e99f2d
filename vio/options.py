"""VIO options: one pydantic struct per component, gathered in `VioConfig` (unknown keys rejected).

Units are in the field comments. Frames: body = IMU = FLU; camera = optical (x right, y down, z fwd);
`T_body_camera` is p_body = T · p_camera (a dataset's cam0 `T_BS`). Defaults were tuned on seeds 0–99
(see BENCHMARKS.md, "VIO").
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from skytwin.core.checks import check_pose
from skytwin.core.config import StrictModel, merge_one_level, validate, validate_merged
from skytwin.core.errors import CheckError, ConfigError
from skytwin.core.frames import STANDARD_GRAVITY_M_S2

#: Standard gravity [m/s²] (ISO 80000-3), what our simulator's IMU uses.
STANDARD_GRAVITY = STANDARD_GRAVITY_M_S2


class ImuNoiseOptions(StrictModel):
    """IMU noise, Kalibr continuous-time figures (a dataset's imu0/sensor.yaml).

    Every PreintegrationCombinedParams covariance is set from these (gtsam's default is I₃):
    gyroscope/accelerometer covariance = (inflation · density)² [(rad/s)²/Hz, (m/s²)²/Hz],
    bias random walks the same way [(rad/s²)²/Hz, (m/s³)²/Hz] (floored by `*_random_walk_floor`,
    since a near-zero walk makes the bias rigid), integration covariance = integration_sigma² [m²].
    """

    gyroscope_noise_density: float = Field(8.73e-5, gt=0.0)  # rad/s/√Hz
    accelerometer_noise_density: float = Field(2.35e-3, gt=0.0)  # m/s²/√Hz
    gyroscope_random_walk: float = Field(1.5e-6, ge=0.0)  # rad/s²/√Hz
    accelerometer_random_walk: float = Field(1.9e-5, ge=0.0)  # m/s³/√Hz
    noise_inflation: float = Field(3.0, ge=1.0)  # white-noise factor (unmodelled vibration, discretisation)
    gyroscope_random_walk_floor: float = Field(1e-5, ge=0.0)  # rad/s²/√Hz
    accelerometer_random_walk_floor: float = Field(1e-3, ge=0.0)  # m/s³/√Hz
    integration_sigma: float = Field(1e-4, gt=0.0)  # m, per-step integration uncertainty
    rate_hz: float = Field(100.0, gt=0.0)


class FrontendOptions(StrictModel):
    """ORB detection bucketed over a grid and pyramidal KLT tracking (pixels unless stated)."""

    max_features: int = Field(500, ge=50, le=4000)  # ORB keypoints kept per detection, spread over the grid
    grid_cols: int = Field(8, ge=1)
    grid_rows: int = Field(6, ge=1)
    fast_threshold: int = Field(12, ge=1)  # ORB's FAST threshold (OpenCV default 20; lower for dark scenes)
    min_distance_px: float = Field(12.0, ge=1.0)  # no new feature this close to a tracked one
    redetect_below: int = Field(300, ge=10)  # re-detect when fewer tracks remain
    klt_window_px: int = Field(15, ge=5)
    klt_levels: int = Field(3, ge=0)
    fb_max_error_px: float = Field(1.0, gt=0.0)  # forward-backward KLT consistency
    ransac_threshold_px: float = Field(1.5, gt=0.0)  # fundamental-matrix RANSAC, frame to frame
    min_tracks: int = Field(20, ge=5)  # fewer than this = visual tracking lost for this frame
    max_frame_gap_s: float = Field(0.5, gt=0.0)  # a longer camera gap resets the tracks


class KeyframeOptions(StrictModel):
    """When a frame becomes a keyframe: by time, parallax and track count."""

    min_interval_s: float = Field(0.15, gt=0.0)
    max_interval_s: float = Field(0.25, gt=0.0)
    parallax_px: float = Field(20.0, gt=0.0)  # median feature motion since the last keyframe
    min_tracked_ratio: float = Field(0.6, gt=0.0, le=1.0)  # of the last keyframe's tracks


class BackendOptions(StrictModel):
    """Fixed-lag smoother, visual factors and priors."""

    smoother: Literal["incremental", "batch"] = "incremental"
    lag_s: float = Field(2.0, gt=0.0)  # keys older than this are marginalised
    pixel_sigma: float = Field(1.0, gt=0.0)  # px, reprojection noise
    disparity_sigma: float = Field(0.6, gt=0.0)  # px of the virtual-stereo disparity (depth prior)
    virtual_baseline_m: float = Field(0.05, gt=0.0)  # m, baseline of the virtual right camera
    huber_k: float = Field(1.345, gt=0.0)  # Huber threshold in whitened units (σ)
    min_depth_m: float = Field(0.3, gt=0.0)
    max_depth_m: float = Field(10.0, gt=0.0)  # depth beyond is not trusted as a prior
    max_observations_per_keyframe: int = Field(70, ge=10)  # visual factors added per keyframe
    min_triangulation_angle_deg: float = Field(1.0, gt=0.0)  # parallax needed to add a depth-less landmark
    max_reprojection_error_px: float = Field(4.0, gt=0.0)  # landmarks beyond this are dropped
    relinearize_threshold: float = Field(0.05, gt=0.0)
    reuse_factor_slots: bool = False  # ISAM2 findUnusedFactorSlots (no RSS difference measured on seed 2)
    extra_iterations: int = Field(0, ge=0)  # extra smoother.update() calls per keyframe
    covariance_every: int = Field(2, ge=1)  # the latest pose's marginal covariance is recomputed every N
    # keyframes (it costs ~30 ms); in between the last one is carried over
    prior_position_sigma_m: float = Field(1e-3, gt=0.0)
    prior_rotation_sigma_rad: float = Field(1e-3, gt=0.0)  # roll/pitch/yaw of the first keyframe
    prior_velocity_sigma_m_s: float = Field(0.05, gt=0.0)
    prior_gyro_bias_sigma: float = Field(2e-3, gt=0.0)  # rad/s
    prior_accel_bias_sigma: float = Field(0.05, gt=0.0)  # m/s²
    #: zero-velocity update: a keyframe whose last `zupt_window_s` of IMU samples are at rest (the `init`
    #: static thresholds) and whose tracks moved less than `zupt_max_parallax_px` since the last keyframe
    #: gets a zero-velocity prior (OpenVINS's ZUPT): a vehicle on the ground, whose camera sees too little
    #: depth to constrain it, does not drift away on the IMU alone
    zupt: bool = True
    zupt_window_s: float = Field(0.4, gt=0.0)
    zupt_max_parallax_px: float = Field(0.5, gt=0.0)
    zupt_blind_gyro_max_rad_s: float = Field(0.01, gt=0.0)  # on the ground, motors off: 0.002–0.004; flying ≥ 0.015
    zupt_velocity_sigma_m_s: float = Field(0.01, gt=0.0)
    vo_motion_sigma_m: float = Field(1.0, gt=0.0)  # vo mode: weak between-pose prior per keyframe [m]
    vo_motion_sigma_rad: float = Field(0.5, gt=0.0)


class InitOptions(StrictModel):
    """Gravity-aligned start from the first IMU samples."""

    min_imu_samples: int = Field(20, ge=2)  # before the first frame can start the estimator
    window_s: float = Field(0.5, gt=0.0)  # samples averaged for gravity and the gyro bias
    static_accel_std_m_s2: float = Field(0.15, gt=0.0)  # below this (and the gyro limit) = at rest
    static_gyro_max_rad_s: float = Field(0.03, gt=0.0)


class CalibrationOptions(StrictModel):
    """Online camera–IMU calibration (`skytwin.vio.calibration`): what `sensor.yaml` claims is a prior.

    The prior σ are a user's belief in their calibration tool (Kalibr reports a few tenths of a degree and a
    few ms when it converges well; these are wider on purpose), not any simulator's constants. The rolling
    shutter's `line_delay_s` (one row's readout [s], the middle row at the stamp) comes from cam0's
    `sensor.yaml` (`shutter: rolling`); each feature is moved to the middle-row time along its pixel
    velocity, and so is the estimated time offset (VINS-Mono's feature-velocity formulation).
    """

    #: the two estimated states are off by default: on the realistic rig their estimates are not yet
    #: better than the written prior (BENCHMARKS.md, "Online calibration"); the row-time model is on
    time_offset: bool = False  # estimate the camera–IMU time offset
    extrinsic_rotation: bool = False  # estimate the camera–IMU mount rotation from frame pairs
    #: the mount (rotation and translation) as a state of the VIO's smoother, seen by every landmark over the
    #: whole flight (`skytwin.vio.backend`); excludes `extrinsic_rotation`
    mount_in_smoother: bool = False
    #: with the mount in the smoother, also the pinhole intrinsics fx, fy, cx, cy (ProjectionFactorPPPC)
    intrinsics_in_smoother: bool = False
    focal_prior_sigma: float = Field(0.01, gt=0.0)  # relative σ of fx and fy's prior (a user's belief)
    principal_point_prior_sigma_px: float = Field(4.0, gt=0.0)  # σ of cx and cy's prior [px]
    rolling_shutter: bool = True  # compensate each row's readout time when the camera is rolling
    line_delay_s: float | None = Field(None, ge=0.0, le=1e-3)  # s per row; None = a global shutter
    written_timeshift_s: float = 0.0  # sensor.yaml's timeshift_cam_imu [s] (already applied to the stamps)
    time_offset_prior_sigma_s: float = Field(0.01, gt=0.0)
    rotation_prior_sigma_deg: float = Field(1.0, gt=0.0)
    translation_prior_sigma_m: float = Field(0.01, gt=0.0)  # the written mount translation's σ (reported)
    #: the smoother's prior σ on the mount translation [m]: held near the written value, since left at
    #: `translation_prior_sigma_m` it ran 2–3 cm off and took up the depth's errors (BENCHMARKS.md)
    mount_translation_sigma_m: float = Field(0.001, gt=0.0)
    gate_sigmas: float = Field(4.0, gt=0.0)  # an estimate farther than this many prior σ is refused
    apply_below: float = Field(0.5, gt=0.0, le=1.0)  # used once its σ < this × the prior σ
    max_pair_interval_s: float = Field(0.12, gt=0.0)  # consecutive frames further apart are not paired
    min_pair_points: int = Field(15, ge=3)  # shared features with depth a pair needs
    features_per_pair: int = Field(40, ge=3)  # an even subset of them is kept
    pixel_sigma_floor_px: float = Field(0.1, gt=0.0)
    velocity_sigma_m_s: float = Field(0.1, gt=0.0)  # how far each pair's translation may leave the VIO's (÷ dt)
    gyro_rotation_sigma_rad_sqrt_s: float = Field(3e-4, gt=0.0)  # the integrated gyro's noise per pair (× √dt):
    # a MEMS gyro with rotor vibration, wider than a datasheet's white noise
    huber_k: float = Field(1.345, gt=0.0)
    window_pairs: int = Field(600, ge=10)  # the newest pairs kept (30 s at 20 Hz)
    min_pairs: int = Field(20, ge=2)
    solve_every: int = Field(20, ge=1)  # pairs between solves

    @model_validator(mode="after")
    def _one_mount_estimate(self) -> CalibrationOptions:
        if self.extrinsic_rotation and self.mount_in_smoother:
            raise ValueError("extrinsic_rotation and mount_in_smoother both estimate the mount rotation; "
                             "switch one off")
        if self.intrinsics_in_smoother and not self.mount_in_smoother:
            raise ValueError("intrinsics_in_smoother needs mount_in_smoother (one factor takes both)")
        return self


class VioConfig(StrictModel):
    """Everything the estimator needs: the camera mount, the IMU noise and each component's options."""

    mode: Literal["vio", "vo"] = "vio"  # vo: camera factors only (IMU used for the first attitude only)
    T_body_camera: list[list[float]] = Field(default_factory=lambda: np.eye(4).tolist())  # p_body = T·p_cam
    gravity_m_s2: float = Field(STANDARD_GRAVITY, gt=0.0)
    imu: ImuNoiseOptions = ImuNoiseOptions()
    frontend: FrontendOptions = FrontendOptions()
    keyframes: KeyframeOptions = KeyframeOptions()
    backend: BackendOptions = BackendOptions()
    init: InitOptions = InitOptions()
    calibration: CalibrationOptions = CalibrationOptions()

    @field_validator("T_body_camera")
    @classmethod
    def _pose(cls, value: list[list[float]]) -> list[list[float]]:
        try:
            check_pose(np.asarray(value, dtype=float), "T_body_camera", tol=1e-5)
        except (CheckError, ValueError) as error:
            raise ValueError(str(error)) from None
        return value

    @property
    def T_body_camera_array(self) -> np.ndarray:
        return np.asarray(self.T_body_camera, dtype=float)

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "vio config") -> VioConfig:
        return validate(cls, data, source)

    @classmethod
    def from_euroc(cls, reader, overrides_source: str | None = None, **overrides: Any) -> VioConfig:
        """Camera mount and IMU noise from a dataset (`skytwin.io.euroc.EurocReader`), other options default.

        The body frame is the IMU frame: a non-identity imu0 `T_BS` is refused. Errors at keys the
        `overrides` gave name `overrides_source` (e.g. the `--config` file) when it is given.
        """
        T_imu = np.asarray(reader.T_BS("imu0"), dtype=float)
        if not np.allclose(T_imu, np.eye(4), atol=1e-9):
            raise ConfigError(f"{reader.root}/imu0/sensor.yaml: T_BS must be identity (body = IMU frame), "
                              f"got {T_imu.tolist()}")
        y = reader.sensor_yaml("imu0")
        imu: dict[str, Any] = {}
        for key in ("gyroscope_noise_density", "accelerometer_noise_density", "gyroscope_random_walk",
                    "accelerometer_random_walk", "rate_hz"):
            if key in y:
                try:
                    imu[key] = float(y[key])
                except (TypeError, ValueError):
                    raise ConfigError(f"{reader.root}/imu0/sensor.yaml: {key} {y[key]!r} is not a number") from None
        data: dict[str, Any] = {"T_body_camera": reader.T_BS("cam0").tolist(), "imu": imu,
                                "calibration": camera_calibration_prior(reader.sensor_yaml("cam0"),
                                                                        f"{reader.root}/cam0/sensor.yaml")}
        data = merge_one_level(data, overrides)
        source = f"{reader.root} (imu0/cam0 sensor.yaml)"
        if overrides_source is not None:
            return validate_merged(cls, data, overrides, source, overrides_source)
        return validate(cls, data, source)


def camera_calibration_prior(cam0: dict[str, Any], source: str) -> dict[str, Any]:
    """The `CalibrationOptions` keys a cam0 `sensor.yaml` states: its time shift and its shutter."""
    out: dict[str, Any] = {}
    for key, name in (("timeshift_cam_imu", "written_timeshift_s"), ("line_delay_s", "line_delay_s")):
        if key in cam0:
            try:
                out[name] = float(cam0[key])
            except (TypeError, ValueError):
                raise ConfigError(f"{source}: {key} {cam0[key]!r} is not a number") from None
    shutter = cam0.get("shutter", "global")
    if shutter not in ("global", "rolling"):
        raise ConfigError(f"{source}: shutter {shutter!r} is neither global nor rolling")
    if shutter == "global":
        out.pop("line_delay_s", None)
    elif "line_delay_s" not in out:
        raise ConfigError(f"{source}: shutter: rolling needs line_delay_s (one row's readout time [s])")
    return out
