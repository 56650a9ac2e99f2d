"""Reprojection checks of a dataset's written calibration against its true one (evaluation only).

How far, in pixels, does a point land when an estimator projects it with the written calibration
(`cam0/sensor.yaml`: intrinsics, distortion, T_BS) instead of the true one (`truth/calibration.yaml`)? The
points are the true camera's rays through a pixel grid at a few depths, carried through the body frame into
the written camera. Both cameras are `skytwin.core.camera_model.CameraModel`s (kornia).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from skytwin.core.camera_model import CameraModel
from skytwin.core.measurements import Intrinsics
from skytwin.io.sensor_yaml import transform_from_yaml

#: depths [m] of the check points: the flights' 3–8 m band and the 10-m end of the depth range
DEPTHS_M = (3.0, 5.0, 8.0)
GRID_STEP_PX = 40


def _camera(section: dict[str, Any], resolution: list[int]) -> CameraModel:
    fx, fy, cx, cy = (float(v) for v in section["intrinsics"])
    model = str(section.get("distortion_model", "none"))
    coefficients = tuple(float(c) for c in section.get("distortion_coefficients", ()))
    return CameraModel(Intrinsics(fx, fy, cx, cy, int(resolution[0]), int(resolution[1]), model,
                                  coefficients if model != "none" else ()))


def calibration_reprojection_px(written: dict[str, Any], true: dict[str, Any], source: str) -> dict[str, float]:
    """Median, 95th percentile and max pixel error of the written calibration, over a grid of the true image
    at `DEPTHS_M`. `written` is cam0/sensor.yaml, `true` truth/calibration.yaml's `cam0` section."""
    resolution = written["resolution"]
    cam_true, cam_written = _camera(true, resolution), _camera(written, resolution)
    T_b_true = transform_from_yaml(true["T_BS"], source)
    T_b_written = transform_from_yaml(written["T_BS"], source)
    T_written_true = np.linalg.inv(T_b_written) @ T_b_true
    w, h = (int(v) for v in resolution)
    v, u = np.mgrid[GRID_STEP_PX // 2:h:GRID_STEP_PX, GRID_STEP_PX // 2:w:GRID_STEP_PX]
    uv = np.stack([u.ravel(), v.ravel()], axis=1).astype(float)
    errors = []
    for depth in DEPTHS_M:
        points = cam_true.unproject(uv, np.full(len(uv), depth))
        errors.append(cam_true.reprojection_error_px(cam_written, points, T_written_true))
    e = np.concatenate(errors)
    return {"median_px": float(np.median(e)), "p95_px": float(np.percentile(e, 95)), "max_px": float(e.max())}
