"""Options of the fusers (pydantic, unknown keys rejected). Defaults were tuned on seeds 0–99 only.

Units are in the names. σ are 1-σ standard deviations.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from skytwin.core.config import StrictModel

#: a generic single-frequency receiver's error split, for every fuser that is not told its own: the share of
#: the reported eph²/epv² that is a slow error, and that error's correlation time [s]. Figures of the
#: receiver class (most of the error atmospheric and orbital, correlated over minutes), never a simulator's.
GENERIC_GPS_BIAS_SHARE = 0.75
GENERIC_GPS_BIAS_TAU_S = 120.0


class GpsImuOptions(StrictModel):
    """`gps_imu`: CombinedImuFactor between keyframes at the GPS fixes, GPS factor on each, ISAM2.

    The GPS σ is the receiver's own eph/epv. Its split into a slow bias and a white part: with
    `gps_error_model` "estimate" (default) the share is estimated from the log's first minutes
    (`fusion.gps_imu.estimate_gps_bias_share`); "fixed", or a user's value (`skytwin fuse
    --gps-bias-share/--gps-bias-tau`), uses `gps_bias_fraction`. The correlation time is
    `gps_bias_tau_s` either way. The defaults are generic single-frequency figures (most of the error
    slow, correlated over minutes), not any simulator's."""

    output_rate_hz: float = Field(10.0, ge=10.0, le=400.0)  # causal output grid (contract: ≥ 10 Hz)
    keyframe_max_gap_s: float = Field(1.0, gt=0.0)  # a keyframe at least this often, fix or not
    # a wheeled ground vehicle (body x forward): 1-σ [m/s] of its body-frame lateral and vertical velocity
    # at each keyframe, which a car on a road keeps near zero; None (drones) = no such constraint
    nonholonomic_sigma_m_s: float | None = Field(None, gt=0.0)
    heading_min_baseline_m: float = Field(8.0, gt=0.0)  # horizontal GPS travel before one heading is kept
    heading_candidates: int = Field(8, ge=1)  # yaw hypotheses run side by side until then (360°/n apart)
    heading_max_wait_s: float = Field(60.0, gt=0.0)  # … or after this long without that travel [s]
    heading_iterations: int = Field(5, ge=0)  # extra ISAM2 steps per fix while several hypotheses run
    fix_iterations: int = Field(1, ge=0)  # … and once one is left
    hypothesis_spread_m: float = Field(1.0, gt=0.0)  # hypotheses' positions disagree more: GPS extrapolation
    yaw_prior_sigma_rad: float = Field(0.6, gt=0.0)  # weak yaw prior on the first keyframe, per hypothesis
    imu_noise_scale: float = Field(2.0, gt=0.0)  # × the sensor.yaml noise densities (unmodelled errors)
    # × the sensor.yaml random walks: a data sheet's in-run stability is a lab figure; on a vehicle the
    # biases wander faster (temperature, vibration). 20 from the KITTI log, every 10th fix (5, 10, 30, 50
    # tried); the synthetic tuning flights were checked against the earlier 5
    imu_bias_walk_scale: float = Field(20.0, gt=0.0)
    imu_max_gap_s: float = Field(1.0, gt=0.0)  # an IMU gap longer than this cuts the log into segments [s]
    gyro_bias_prior_rad_s: float = Field(5e-3, gt=0.0)
    accel_bias_prior_m_s2: float = Field(0.1, gt=0.0)
    tilt_prior_rad: float = Field(0.05, gt=0.0)  # initial roll/pitch from the accelerometer at rest
    moving_tilt_scale: float = Field(4.0, ge=1.0)  # × tilt_prior_rad when the IMU says not at rest
    # first velocity 0 ± this: weak, as an IMU cannot tell standing from cruising (a car at speed)
    velocity_prior_m_s: float = Field(30.0, gt=0.0)
    rest_window_s: float = Field(0.25, gt=0.0)  # IMU around the first fix looked at for rest and tilt [s]
    gps_sigma_scale: float = Field(1.0, gt=0.0)  # × eph/epv
    gps_bias_model: bool = True  # GPS error as Gauss–Markov bias + white (as the pose graph's robust mode)
    gps_error_model: Literal["estimate", "fixed"] = "estimate"  # the bias share from the log, or as given
    gps_model_window_s: float = Field(180.0, gt=0.0)  # log span the share is estimated over [s]
    gps_model_min_fixes: int = Field(20, ge=3)  # fewer fixes in it: `gps_bias_fraction` is used
    gps_bias_share_min: float = Field(0.05, gt=0.0, lt=1.0)  # clip of the estimated share
    gps_bias_share_max: float = Field(0.95, gt=0.0, lt=1.0)
    gps_bias_fraction: float = Field(GENERIC_GPS_BIAS_SHARE, gt=0.0, lt=1.0)  # share of eph²/epv² that is slow
    gps_bias_tau_s: float = Field(GENERIC_GPS_BIAS_TAU_S, gt=0.0)  # its correlation time [s]
    smoother_max_iterations: int = Field(30, ge=1)  # LM iterations of the final whole-log smoothing


class PoseGraphOptions(StrictModel):
    """`gps_vo_imu` / `gps_vo_imu_naive`: VIO keyframes + GPS in one ISAM2 graph.

    `robust` switches on everything the naive baseline lacks: the Huber kernel, the χ² gate and the
    CUSUM drift detector.
    """

    robust: bool = True
    vio_fallback_var: float = Field(0.1, gt=0.0)  # the paper's VIO covariance, used when no marginal is given
    vio_min_step_var: float = Field(1e-6, gt=0.0)  # floor on each relative translation variance [m²]
    vio_min_step_rot_var: float = Field(1e-8, gt=0.0)  # floor on each relative rotation variance [rad²]
    vio_cov_scale: float = Field(1.0, gt=0.0)  # × the relative covariance derived from the VIO marginals
    # caps on each relative variance: a VIO that re-initialised reports huge covariances, and a keyframe held
    # only that loosely leaves ISAM2 "indeterminate"; capped, the step still counts, as little as this says
    vio_max_step_var: float = Field(0.25, gt=0.0)  # [m²]
    vio_max_step_rot_var: float = Field(0.01, gt=0.0)  # [rad²]
    vio_rel_sigma_per_m: float = Field(0.002, ge=0.0)  # extra translation σ per metre travelled [m/m]
    vio_rel_sigma_rot_rad: float = Field(2e-4, ge=0.0)  # extra rotation σ per keyframe step [rad]
    # extra translation random walk per axis [m/√s, world]: a VIO whose calibration is off drifts at a steady
    # velocity its own covariance does not describe; without this the graph holds that drift against the GPS
    vio_rel_sigma_per_sqrt_s: float = Field(0.0, ge=0.0)
    # … the same, on the vertical axis only: a mount rotation error of 1° tilts the VIO's climb, and 400-s flights
    # drifted 5–22 m up or down. 0.1 m/√s (3.2 m over 1000 s) took the robust graph's NEES from 68–230 to 5–20
    # on the `paper` tuning flights for 2.5 % more ATE (BENCHMARKS.md, "The pose graph's step faults and its VIO")
    vio_vertical_sigma_per_sqrt_s: float = Field(0.1, ge=0.0)
    tilt_sigma_rad: float = Field(0.01, gt=0.0)  # VIO gravity direction as an attitude factor per keyframe
    # `vo_imu`'s reported covariance: the VIO's marginals describe its noise, not the calibration it was given,
    # whose error drifts it steadily (fully correlated, so not a random walk), from zero at its first pose. A
    # mount rotation error δ tilts the camera's travel: the height drifts by ≈ δ per metre flown horizontally.
    # σ of that climb [m/m]; the default is the VIO's calibration prior, 1° (`CalibrationOptions.
    # rotation_prior_sigma_deg`). Then the horizontal drift (scale and intrinsics errors; a yaw error is its
    # gauge's) per metre of path [m per axis per m], set on tuning flights for a mean NEES of 3 (BENCHMARKS.md,
    # "The VIO's covariance and its calibration"). The pose graphs read the VIO's own marginals instead
    vo_imu_climb_per_m: float = Field(0.0175, ge=0.0)
    vo_imu_horizontal_drift_per_m: float = Field(0.0045, ge=0.0)
    gps_sigma_scale: float = Field(1.0, gt=0.0)  # × eph/epv
    match_max_gap_s: float = Field(0.5, gt=0.0)  # a fix needs VIO poses within this much on both sides
    align_min_baseline_m: float = Field(5.0, gt=0.0)  # horizontal travel before the first 4-DoF alignment
    align_min_fixes: int = Field(4, ge=2)
    gps_bias_model: bool = True  # GPS error as Gauss–Markov bias + white (robust mode only; naive is white)
    gps_bias_fraction: float = Field(GENERIC_GPS_BIAS_SHARE, gt=0.0, lt=1.0)  # share of eph²/epv² that is slow
    gps_bias_tau_s: float = Field(GENERIC_GPS_BIAS_TAU_S, gt=0.0)  # its correlation time [s]
    #: "estimate": the slow share is measured online on the fixes' changes against the VIO
    #: (`fusion.gps_error_split`), `gps_bias_fraction` until `gps_model_min_fixes` of them are in; "fixed":
    #: the given `gps_bias_fraction` throughout
    gps_error_model: Literal["estimate", "fixed"] = "estimate"
    gps_model_min_fixes: int = Field(30, ge=3)
    gps_bias_share_min: float = Field(0.05, gt=0.0, lt=1.0)  # clip of the estimated share
    gps_bias_share_max: float = Field(0.95, gt=0.0, lt=1.0)
    huber_k: float = Field(1.5, gt=0.0)  # Huber threshold on the whitened GPS residual
    gate_chi2_p: float = Field(0.999, gt=0.5, lt=1.0)  # χ²(3) gate probability
    cusum_k: float = Field(0.5, ge=0.0)  # CUSUM allowance, in σ of the normalised innovation
    cusum_h: float = Field(6.0, gt=0.0)  # CUSUM alarm threshold
    # drift detection starts once the alignment's heading is this well known (1-σ of its yaw [deg]): until then
    # a slow GPS drift cannot be told from the heading the same fixes are still estimating, and removing them
    # on an alarm would take away the heading itself
    drift_arm_yaw_sigma_deg: float = Field(5.0, gt=0.0)
    recover_fixes: int = Field(3, ge=1)  # consecutive consistent fixes that end a fault state
    # a level shift in the fixes against the VIO's dead reckoning (`FixJumps`) of more than `step_jump_sigma` ×
    # its own robust σ (measured on the fixes, not taken from eph) and at least `step_jump_min_m`, that does not
    # take the fixes back to an earlier level, is a step fault's start: the GPS is held until a later shift undoes
    # it, or for `step_max_hold_s`. Without it the hold's growing uncertainty lets the stepped fixes in. None: off
    step_jump_sigma: float | None = Field(5.0, gt=0.0)
    step_jump_min_m: float = Field(3.0, gt=0.0)
    step_max_hold_s: float = Field(120.0, gt=0.0)
    #: ENU height [m] of the body at the VIO's first keyframe when it starts at rest on the launch pad (a
    #: site fact, like the ENU origin, plus the vehicle's nominal rest height); None = unknown. It fixes the
    #: VIO → ENU vertical offset, which a single-frequency GPS knows only to its epv (2–3 m)
    takeoff_height_m: float | None = None
    takeoff_height_sigma_m: float = Field(0.1, gt=0.0)
    #: the robust graph takes the depth camera's ground ranges (`GroundRange`, pushed by the caller) as the body's
    #: height above the ground, whose ENU height is `ground_height_m` (the flat site's survey, the same prior the
    #: twin EKF is given): the graph's second vertical reference, besides the receiver's epv, against the VIO's
    #: climb. At most one every `ground_range_period_s`, on a χ²₁ gate at `gate_chi2_p` (a roof fails it), with
    #: the Huber kernel. The naive graph (the paper's) takes none
    ground_range: bool = True
    ground_height_m: float = 0.0
    ground_range_period_s: float = Field(0.5, gt=0.0)
