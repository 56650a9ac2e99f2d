"""The rig's calibration: what is true (the renderer and the simulator use it) and what is written.

A calibration tool never reports the truth. `draw_calibration` draws, once per seed (stream
"calibration"), how the true rig differs from the scenario's values, which are what the tool reported and
what `sensor.yaml` holds (`skytwin.core.scenario.CalibrationConfig` gives the 1-σ). `truth/calibration.yaml`
holds the true values under the same keys (evaluation only).

Frames: camera optical (x right, y down, z forward), body FLU; T_body_camera maps p_camera → p_body.
Time: Kalibr's convention t_imu = t_cam + timeshift_cam_imu, so a frame truly exposed at t is stamped
t − timeshift_cam_imu + jitter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from skytwin.core.measurements import Intrinsics
from skytwin.core.scenario import ImuConfig, Scenario

#: the ImuConfig fields a calibration error perturbs, with their sensor.yaml / truth key names
IMU_CAL_KEYS = {"gyro_scale_factor": "gyroscope_scale_factor", "gyro_misalignment_rad": "gyroscope_misalignment_rad",
                "accel_scale_factor": "accelerometer_scale_factor",
                "accel_misalignment_rad": "accelerometer_misalignment_rad"}


@dataclass(frozen=True)
class RigCalibration:
    """True and written calibration of one seed's rig (see the module docstring for the conventions)."""

    perfect: bool
    intrinsics_true: Intrinsics
    intrinsics_written: Intrinsics
    T_body_camera_true: np.ndarray
    T_body_camera_written: np.ndarray
    imu_true: ImuConfig  #: the simulator's IMU (scale factor and misalignment drawn)
    imu_written: ImuConfig  #: what the calibration reported (the scenario's)
    timeshift_true_s: float
    timeshift_written_s: float
    jitter_s: float
    imu_noise_written: dict[str, float] | None  #: the datasheet figures (None: the generator's, when perfect)
    distortion_error: tuple[float, ...] = (0.0,) * 5  #: written − true Brown–Conrady coefficients k1 k2 p1 p2 k3
    line_delay_s: float | None = None  #: rolling shutter: one row's readout delay [s] (None: global shutter)

    def written_distortion(self, true_coefficients) -> tuple[float, ...]:
        """The coefficients a calibration tool reports for a lens whose truth is `true_coefficients`."""
        return tuple(float(c + e) for c, e in zip(true_coefficients, self.distortion_error, strict=False))

    def stamp_rng(self, scenario: Scenario) -> np.random.Generator:
        """The per-frame jitter's own stream."""
        return scenario.rng("cam0.stamps")

    def stamp(self, t_true: float, rng: np.random.Generator) -> float:
        """The camera's stamp [s] of a frame truly exposed at `t_true` (never negative, whole ns)."""
        if self.perfect:
            return t_true
        jitter = float(rng.normal(0.0, self.jitter_s)) if self.jitter_s > 0 else 0.0
        # on the dataset's integer-ns grid, so an online estimator sees exactly the times a reader gives back
        return round(max(0.0, t_true - self.timeshift_true_s + jitter) * 1e9) / 1e9

    def imu_keys(self, imu: ImuConfig) -> dict[str, list[float]]:
        """The IMU's scale factor and misalignment under their sensor.yaml keys."""
        return {key: [float(v) for v in getattr(imu, field)] for field, key in IMU_CAL_KEYS.items()}

    def truth_yaml(self, imu_noise_true: dict[str, float], camera, shutter: dict | None = None) -> dict:
        """truth/calibration.yaml: the true values under the sensor.yaml keys (`camera`: the true camera's
        intrinsics, with its distortion, or None; `shutter`: its shutter keys)."""
        out: dict = {"comment": "the rig's true calibration (evaluation only); sensor.yaml holds what a calibration "
                                "tool reported. timeshift_cam_imu: t_imu = t_cam + shift [s]"}
        if camera is not None:
            k = camera
            out["cam0"] = {"intrinsics": k.as_list(), "distortion_model": k.distortion_model,
                           "distortion_coefficients": [float(c) for c in k.distortion_coefficients]
                           or [0.0, 0.0, 0.0, 0.0],
                           "T_BS": _transform(self.T_body_camera_true),
                           "timeshift_cam_imu": float(self.timeshift_true_s),
                           "timestamp_jitter_s": float(self.jitter_s), **(shutter or {})}
        out["imu0"] = {**{k: float(v) for k, v in imu_noise_true.items()}, **self.imu_keys(self.imu_true)}
        return out


def _transform(T: np.ndarray) -> dict:
    return {"cols": 4, "rows": 4, "data": [float(v) for v in np.asarray(T, float).reshape(-1)]}


def draw_calibration(scenario: Scenario, intrinsics: Intrinsics, T_body_camera: np.ndarray) -> RigCalibration:
    """The seed's true calibration around the written one (`intrinsics`, `T_body_camera`, the scenario's IMU).

    The draws always happen in the same order, so one explicit `true_*` value does not shift the others.
    """
    c = scenario.calibration
    if c.perfect:
        return RigCalibration(True, intrinsics, intrinsics, T_body_camera, T_body_camera, scenario.imu, scenario.imu,
                              0.0, 0.0, 0.0, None)
    rng = scenario.rng("calibration")
    d_focal = rng.normal(0.0, c.focal_sigma_fraction, 2)
    d_centre = rng.normal(0.0, c.principal_point_sigma_px, 2)
    d_rot = rng.normal(0.0, np.radians(c.extrinsic_rotation_sigma_deg), 3)
    d_trans = rng.normal(0.0, c.extrinsic_translation_sigma_m, 3)
    d_scale = rng.normal(0.0, c.imu_scale_sigma_fraction, 6)
    d_mis = rng.normal(0.0, np.radians(c.imu_misalignment_sigma_deg), 6)
    offset = float(rng.uniform(*c.time_offset_s))
    d_shift = float(rng.normal(0.0, c.timeshift_estimate_sigma_s))
    d_dist = tuple(float(v) for v in rng.normal(0.0, 1.0, 5) * np.asarray(c.distortion_sigma))

    k = intrinsics
    if c.true_intrinsics is not None:
        fx, fy, cx, cy = c.true_intrinsics
    else:  # written − true = d, so true = written − d
        fx, fy = k.fx * (1.0 - d_focal[0]), k.fy * (1.0 - d_focal[1])
        cx, cy = k.cx - d_centre[0], k.cy - d_centre[1]
    k_true = Intrinsics(fx, fy, cx, cy, k.width, k.height, k.distortion_model, k.distortion_coefficients)

    T_true = np.array(T_body_camera, float)
    if c.true_R_body_camera is not None:
        T_true[:3, :3] = np.asarray(c.true_R_body_camera, float)
    else:  # a small body-frame rotation error of the mount
        T_true[:3, :3] = Rotation.from_rotvec(d_rot).as_matrix() @ T_true[:3, :3]
    T_true[:3, 3] = c.true_translation_body_m if c.true_translation_body_m is not None else T_true[:3, 3] - d_trans

    imu = scenario.imu
    imu_true = imu.model_copy(update={
        "gyro_scale_factor": tuple(float(v) for v in np.asarray(imu.gyro_scale_factor) - d_scale[:3]),
        "accel_scale_factor": tuple(float(v) for v in np.asarray(imu.accel_scale_factor) - d_scale[3:]),
        "gyro_misalignment_rad": tuple(float(v) for v in np.asarray(imu.gyro_misalignment_rad) - d_mis[:3]),
        "accel_misalignment_rad": tuple(float(v) for v in np.asarray(imu.accel_misalignment_rad) - d_mis[3:]),
    })
    shift_true = c.true_timeshift_cam_imu_s if c.true_timeshift_cam_imu_s is not None else -offset
    shift_written = 0.0 if c.written_timeshift == "zero" else shift_true + d_shift
    noise = {"gyroscope_noise_density": c.gyroscope_noise_density, "gyroscope_random_walk": c.gyroscope_random_walk,
             "accelerometer_noise_density": c.accelerometer_noise_density,
             "accelerometer_random_walk": c.accelerometer_random_walk}
    return RigCalibration(False, k_true, k, T_true, np.array(T_body_camera, float), imu_true, imu,
                          float(shift_true), float(shift_written), float(c.timestamp_jitter_s), noise, d_dist)
