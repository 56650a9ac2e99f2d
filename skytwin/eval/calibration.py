"""How far the VIO's camera–IMU calibration is from the rig's truth (evaluation only: reads truth/).

Two figures, each for the written calibration (`cam0/sensor.yaml`, the VIO's prior) and for the online
estimate when there is one: the camera–IMU time offset error [ms] (Kalibr's `timeshift_cam_imu`, t_imu =
t_cam + shift) and the mount rotation error [deg] (the angle of R_estimate·R_true⁻¹). The estimate is read
from the rows of a `NAME.calibration.csv` table (`skytwin.io.calibration_csv`), at the first solve at least
`after_s` after the first one and at the last.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from skytwin.io.euroc import EurocReader
from skytwin.io.truth import TruthReader


def _rotation(T: Any) -> Rotation:
    data = T["data"] if isinstance(T, dict) else T
    return Rotation.from_matrix(np.asarray(data, float).reshape(4, 4)[:3, :3])


def _translation(T: Any) -> np.ndarray:
    data = T["data"] if isinstance(T, dict) else T
    return np.asarray(data, float).reshape(4, 4)[:3, 3]


def calibration_errors(dataset: str | Path, t: np.ndarray, values: np.ndarray, sigmas: np.ndarray,
                       after_s: float = 30.0) -> dict[str, Any] | None:
    """{"prior": {time_offset_ms, rotation_deg, translation_mm}, "at_30s" / "final": the same plus the time offset's
    and the rotation's 1-σ} (the estimate
    keys only when the table has rows), or None for a dataset without truth/calibration.yaml or camera truth.

    `t` [s], `values` and `sigmas` (N×7, `timeshift_s, rx, ry, rz, tx, ty, tz`) as `calibration_table` or
    `read_calibration_csv` give them."""
    truth = TruthReader(dataset).calibration()
    if truth is None or "cam0" not in truth:
        return None
    cam_true, cam_written = truth["cam0"], EurocReader(dataset).sensor_yaml("cam0")
    R_true = _rotation(cam_true["T_BS"])
    shift_true = float(cam_true["timeshift_cam_imu"])
    shift_written = float(cam_written.get("timeshift_cam_imu", 0.0))
    t_true = _translation(cam_true["T_BS"])
    out: dict[str, Any] = {"prior": {
        "time_offset_ms": 1e3 * (shift_written - shift_true),
        "rotation_deg": float(np.degrees((_rotation(cam_written["T_BS"]) * R_true.inv()).magnitude())),
        "translation_mm": float(1e3 * np.linalg.norm(_translation(cam_written["T_BS"]) - t_true))}}
    t = np.asarray(t, float).reshape(-1)
    if not len(t):
        return out
    values, sigmas = np.asarray(values, float).reshape(len(t), -1), np.asarray(sigmas, float).reshape(len(t), -1)
    later = np.flatnonzero(t - t[0] >= after_s)
    for label, i in (("at_30s", int(later[0]) if len(later) else None), ("final", len(t) - 1)):
        if i is None:
            continue
        R_estimate = Rotation.from_rotvec(values[i, 1:4])
        out[label] = {"t_s": float(t[i]),
                      "time_offset_ms": 1e3 * (values[i, 0] - shift_true),
                      "time_offset_sigma_ms": 1e3 * sigmas[i, 0],
                      "rotation_deg": float(np.degrees((R_estimate * R_true.inv()).magnitude())),
                      "rotation_sigma_deg": float(np.degrees(np.max(sigmas[i, 1:4]))),
                      "translation_mm": float(1e3 * np.linalg.norm(values[i, 4:7] - t_true))}
    return out
