"""Camera faults as image processing on a finished colour frame (uint8 RGB), OpenCV per pixel.

The scenario's `camera_faults` (`skytwin.core.scenario.CameraFaultConfig`) say when and how strongly; the rig
applies them to the frames whose true exposure time falls in a window. The transforms are deterministic
(no random numbers), so the frames outside the windows are byte-identical to a flight without faults.
"""

from __future__ import annotations

import cv2
import numpy as np

from skytwin.core.errors import RenderError

#: exposure factor at magnitude 1 (3 stops)
EXPOSURE_STOPS_FACTOR = 7.0
#: σ [px] of the blur a featureless fault blends towards: wider than ORB's 31-px patch
FEATURELESS_SIGMA_PX = 12.0


def apply_camera_fault(rgb: np.ndarray, kind: str, magnitude: float) -> np.ndarray:
    """The faulty version of `rgb` (uint8 H×W×3); `magnitude` in (0, 1]."""
    m = float(magnitude)
    if kind == "blackout":
        return cv2.convertScaleAbs(rgb, alpha=1.0 - m)
    if kind == "overexposed":
        return cv2.convertScaleAbs(rgb, alpha=1.0 + EXPOSURE_STOPS_FACTOR * m)  # saturates at 255
    if kind == "underexposed":
        return cv2.convertScaleAbs(rgb, alpha=1.0 / (1.0 + EXPOSURE_STOPS_FACTOR * m))  # quantises away detail
    if kind == "featureless":
        blurred = cv2.GaussianBlur(rgb, (0, 0), FEATURELESS_SIGMA_PX)
        return cv2.addWeighted(rgb, 1.0 - m, blurred, m, 0.0)
    raise RenderError(f"unknown camera fault kind {kind!r}; known: blackout, overexposed, underexposed, featureless")


def faulty_frame(rgb: np.ndarray, t: float, faults) -> np.ndarray:
    """`rgb` with every fault whose window holds the true exposure time `t` [s] applied, in order."""
    for fault in faults:
        if fault.contains(t):
            rgb = apply_camera_fault(rgb, fault.kind, fault.magnitude)
    return rgb
