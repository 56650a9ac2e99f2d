"""The rolling shutter moves each row the way the scene moves: a row read later shows the content where
the image flow has carried it (what a VIO's row-time model assumes)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from skytwin.core.measurements import Intrinsics
from skytwin.render.effects import CameraMotion, ColorPipeline, EffectParams


def bar_position(omega_optical: np.ndarray, line_readout_s: float = 30e-6) -> Callable[[int], float]:
    """Render a bright vertical bar at u = 320 (5 m away) through the rolling shutter while the camera turns
    at `omega_optical` [rad/s, optical frame]; returns row → the bar's intensity-weighted column [px]."""
    intr = Intrinsics(600.0, 600.0, 320.0, 240.0, 640, 480)
    pipe = ColorPipeline(intr, effects=("rolling_shutter",), params=EffectParams(line_readout_s=line_readout_s))
    rgb = np.full((480, 640, 3), 20, np.uint8)
    rgb[:, 318:323] = 230
    depth = np.full((480, 640), 5.0, np.float32)
    out, _ = pipe.apply(rgb, depth, 0.0, CameraMotion(np.zeros(3), np.asarray(omega_optical, float)))
    grey = out.astype(float).mean(axis=2)

    def bar_u(row: int) -> float:
        line = grey[row] - grey[row].min()
        return float((line * np.arange(640)).sum() / line.sum())

    return bar_u


def test_a_later_row_shows_the_content_further_along_the_flow():
    # yawing right about the optical y axis (y down): the scene flows to the left at fx·ω = 600 px/s
    bar_u = bar_position(np.array([0.0, 1.0, 0.0]))
    shift = 600.0 * 240 * 30e-6  # 4.3 px at the last row, −4.3 px at the first
    assert abs(bar_u(240) - 320.0) < 0.5
    assert bar_u(479) < 320.0 - 0.8 * shift  # read later: moved further left, with the flow
    assert bar_u(0) > 320.0 + 0.8 * shift


def test_each_pixel_moves_with_its_own_flow_under_a_roll():
    """Rolling about the optical axis does not move the image centre, but it moves the rows above and below
    it sideways in opposite directions, and they are read at opposite times: a vertical bar through the
    centre bends into a parabola, both ends to the same side."""
    bar_u = bar_position(np.array([0.0, 0.0, 1.0]))
    # at the last row y = 239/600: u̇ = fx·y·ω_z = 239 px/s over τ = +239 × 30 µs: +1.7 px; at the first row
    # u̇ = −240 px/s over τ = −240 × 30 µs: +1.7 px too
    shift = 239.0 * 239 * 30e-6
    assert abs(bar_u(240) - 320.0) < 0.3
    assert abs(bar_u(479) - (320.0 + shift)) < 0.4
    assert abs(bar_u(0) - (320.0 + shift)) < 0.4
