"""The stereo depth model: σZ = Z²·σ_sub/(f_d·B), range limits, invalid = 0."""

import numpy as np
import pytest

from skytwin.core.frames import make_transform
from skytwin.render.depth_noise import DepthNoiseParams, DepthSensor

NADIR = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])  # optical z down, x east


@pytest.mark.parametrize("height_m, formula_mm", [(2.0, 15.1), (5.0, 94.3)])
def test_depth_sigma_matches_the_stereo_formula(noisy_camera, height_m, formula_mm):
    p = DepthNoiseParams()
    assert 1000 * height_m**2 * p.subpixel_sigma_px / (p.focal_depth_px * p.baseline_m) == pytest.approx(
        formula_mm, rel=0.01)
    errors = []
    for k in range(4):  # several frames over flat pitch, away from the markings
        T = make_transform(NADIR, [25.0 + 0.3 * k, 15.0, height_m + 0.01])
        frame, truth = noisy_camera.render(T, t=0.05 * k)
        valid = (frame.depth > 0) & (truth.depth_m > 0)
        errors.append(frame.depth[valid] / 1000.0 - truth.depth_m[valid])
    sigma_mm = 1000 * np.std(np.concatenate(errors))
    assert sigma_mm == pytest.approx(formula_mm, rel=0.20)


def test_out_of_range_and_sky_are_zero():
    sensor = DepthSensor(8, 1, focal_color_px=612.4, seed=0,
                         params=DepthNoiseParams(speckle_dropout=0.0, dark_dropout=0.0))
    z = np.array([[0.0, 0.05, 0.5, 1.0, 3.0, 9.0, 12.0, 1e4]], np.float32)
    d = sensor.measure(z)
    assert d.dtype == np.uint16
    assert d[0, 0] == 0 and d[0, 1] == 0 and d[0, 6] == 0 and d[0, 7] == 0
    assert np.all(d[0, 2:6] > 0)


def test_occlusion_shadow_sits_left_of_a_foreground_edge():
    """Left-referenced stereo: background just left of a near object is unseen by the right imager."""
    z = np.full((40, 200), 8.0, np.float32)
    z[:, 100:] = 1.0  # a near wall on the right half
    sensor = DepthSensor(200, 40, focal_color_px=612.4, seed=0,
                         params=DepthNoiseParams(speckle_dropout=0.0, dark_dropout=0.0))
    d = sensor.measure(z)
    invalid_cols = np.where((d == 0).mean(axis=0) > 0.9)[0]
    # disparity jump (colour px): f·B·(1/1 − 1/8) ≈ 26.8 px, all of it left of column 100
    assert invalid_cols.min() >= 100 - 30 and invalid_cols.max() < 100
    assert len(invalid_cols) >= 20


def test_dark_surfaces_drop_out():
    sensor = DepthSensor(100, 100, focal_color_px=612.4, seed=1, params=DepthNoiseParams(speckle_dropout=0.0))
    z = np.full((100, 100), 3.0, np.float32)
    rgb = np.full((100, 100, 3), 120, np.uint8)
    rgb[:, :50] = 5
    d = sensor.measure(z, rgb)
    assert (d[:, :50] == 0).mean() == pytest.approx(0.7, abs=0.05)
    assert (d[:, 50:] == 0).mean() == 0.0


def _quiet(**extra) -> DepthNoiseParams:
    return DepthNoiseParams(speckle_dropout=0.0, dark_dropout=0.0, **extra)


def test_correlated_noise_keeps_each_pixels_sigma_and_is_shared_by_neighbours():
    z = np.full((240, 320), 4.0, np.float32)
    errors = {}
    for corr in (0.0, 1.5):
        sensor = DepthSensor(320, 240, focal_color_px=612.4, seed=2, params=_quiet(correlation_px=corr))
        errors[corr] = sensor.measure(z).astype(float) / 1000.0 - 4.0
    formula = 4.0**2 * 0.08 / (424.0 * 0.050)
    for e in errors.values():
        assert np.std(e) == pytest.approx(formula, rel=0.15)
    neighbour = {c: np.corrcoef(e[:, :-1].ravel(), e[:, 1:].ravel())[0, 1] for c, e in errors.items()}
    assert abs(neighbour[0.0]) < 0.1 and neighbour[1.5] > 0.6


def test_surfaces_seen_at_grazing_incidence_drop_out():
    """A plane tilted away from the camera: at 40° every pixel stays, at 86° most are lost."""
    w, h, f = 200, 100, 612.4
    x = (np.arange(w, dtype=np.float32) - (w - 1) / 2) / f
    for tilt_deg, lost in ((40.0, (0.0, 0.01)), (86.0, (0.7, 1.0))):
        # plane z = 3 + tan(tilt)·X through the optical axis: along the ray (x, ·, 1): z = 3 / (1 − tan·x)
        z = np.tile(3.0 / (1.0 - np.tan(np.radians(tilt_deg)) * x), (h, 1)).astype(np.float32)
        z[(z <= 0) | (z > 9.0)] = 0.0
        sensor = DepthSensor(w, h, focal_color_px=f, seed=0,
                             params=_quiet(grazing_start_deg=75.0, grazing_full_deg=88.0))
        d = sensor.measure(z)
        centre = d[:, w // 2 - 10: w // 2 + 10]  # where the incidence angle is the tilt
        assert lost[0] <= (centre == 0).mean() <= lost[1], tilt_deg


def test_flying_pixels_sit_between_the_surfaces_at_a_depth_edge_only_when_on():
    z = np.full((60, 120), 6.0, np.float32)
    z[:, 60:] = 2.0  # a near box on the right; the shadow falls left of the edge, flying pixels at it
    between = {}
    for fraction in (0.0, 0.5):
        sensor = DepthSensor(120, 60, focal_color_px=612.4, seed=4,
                             params=_quiet(flying_pixel_fraction=fraction, subpixel_sigma_px=0.0))
        d = sensor.measure(z).astype(float) / 1000.0
        between[fraction] = (d > 2.1) & (d < 5.9)
        assert not between[fraction][:, :55].any() and not between[fraction][:, 65:].any()  # only at the edge
    assert not between[0.0].any()
    # about half the edge pixels fly; some of those on the background side fall in the occlusion shadow
    assert 0.1 <= between[0.5][:, 58:62].any(axis=1).mean() <= 0.9
