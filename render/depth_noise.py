"""RealSense-D435-like depth: stereo noise in disparity, quantisation, range limits and dropouts.

A stereo camera measures disparity d = f_d·B/Z with a roughly constant sub-pixel error σ_sub, so
the depth error grows as σZ = Z²·σ_sub/(f_d·B). f_d is the *depth imager's* focal length
(≈ 424 px at 848×480), not the colour camera's: σZ is 3.8 mm at 1 m, 15 mm at 2 m, 94 mm at 5 m.
Dropouts: pixels the right imager cannot see (occlusion shadows beside depth discontinuities,
whose width is the disparity jump), dark low-texture surfaces, and out-of-range depth.
Output is uint16 in 1/`depth_scale` metres (1000 per metre), 0 = invalid.

Three effects of block-matching stereo are off by default (the older data) and on with the dataset's
`sensor_realism: on` (`REALISTIC_DEPTH`):
- the disparity error is spatially correlated (neighbouring pixels share most of their matching window),
  at the same per-pixel σ_sub, and independent from frame to frame;
- surfaces seen at grazing incidence drop out (their texture is smeared along the epipolar line);
- flying pixels: at a depth edge the matching window straddles both surfaces, so some edge pixels take a
  depth between the two.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class DepthNoiseParams:
    focal_depth_px: float = 424.0  # D435 depth imager at 848×480
    baseline_m: float = 0.050
    subpixel_sigma_px: float = 0.08
    subpixel_step_px: float = 1.0 / 32.0  # disparity quantisation (D4 ASIC sub-pixel resolution)
    min_depth_m: float = 0.11
    max_depth_m: float = 10.0
    dark_threshold: int = 22  # colour (0–255) below which the surface is "dark"
    dark_dropout: float = 0.7  # probability of losing a dark pixel
    speckle_dropout: float = 0.002  # random isolated holes
    depth_scale: float = 1000.0  # units per metre (RealSense-native)
    correlation_px: float = 0.0  # Gaussian σ [px] of the disparity error's spatial correlation (0: white)
    grazing_start_deg: float = 90.0  # incidence angle where dropout starts (90: never) ...
    grazing_full_deg: float = 90.0  # ... and where every pixel is lost (linear in between)
    flying_pixel_fraction: float = 0.0  # share of depth-edge pixels that take a depth between the surfaces
    edge_jump_fraction: float = 0.1  # a 3×3 neighbourhood whose depth spans more than this × its nearest is an edge


#: a D435 at its default preset: a ~7×7 matching window, dropout past 75–88° incidence, half the edge pixels flying
REALISTIC_DEPTH = DepthNoiseParams(correlation_px=1.5, grazing_start_deg=75.0, grazing_full_deg=88.0,
                                   flying_pixel_fraction=0.5)


class DepthSensor:
    """Turns a clean z-depth image [m] into a noisy RealSense-like uint16 depth image."""

    def __init__(self, width: int, height: int, focal_color_px: float, seed: int = 0,
                 params: DepthNoiseParams | None = None, enabled: bool = True) -> None:
        self.params = params or DepthNoiseParams()
        self.enabled = enabled
        self._rng = np.random.default_rng([seed, 0xDE97])
        # disparity at colour resolution: shadows are measured in colour pixels
        self._fb_color = focal_color_px * self.params.baseline_m
        # each pixel's viewing ray (x, y, 1) at colour resolution, for the incidence angle
        f = np.float32(focal_color_px)
        self._ray_x = ((np.arange(width, dtype=np.float32) - (width - 1) / 2) / f)[None, :]
        self._ray_y = ((np.arange(height, dtype=np.float32) - (height - 1) / 2) / f)[:, None]
        self._ray_norm2 = self._ray_x**2 + self._ray_y**2 + np.float32(1.0)
        self._focal_color = float(focal_color_px)
        self._noise = np.empty((height, width), np.float32)
        self._uniform = np.empty((height, width), np.uint16)

    def measure(self, depth_m: np.ndarray, rgb: np.ndarray | None = None) -> np.ndarray:
        """Noisy uint16 depth aligned with `depth_m` (z-depth, metres; 0 = no surface)."""
        return self.measure_before_color(depth_m, with_color=rgb is not None)(rgb)

    def measure_before_color(self, depth_m: np.ndarray, with_color: bool = True):
        """`measure` in two parts, so the depth model can run beside the colour effects: everything but the
        dark-surface dropout now (every random draw included, in `measure`'s order), and a function of the
        final colour image that finishes the depth. The same numbers as `measure(depth_m, rgb)`."""
        p = self.params
        z = depth_m.astype(np.float32, copy=False)
        if not self.enabled:
            valid = cv2.inRange(z, p.min_depth_m, p.max_depth_m)
            depth = np.where(valid > 0, z * np.float32(p.depth_scale) + np.float32(0.5), 0).astype(np.uint16)
            return lambda rgb: depth
        fb = np.float32(p.focal_depth_px * p.baseline_m)
        cv2.setRNGSeed(int(self._rng.integers(0, 2**31 - 1)))
        if p.flying_pixel_fraction > 0:
            z = self._flying_pixels(z)
        with np.errstate(divide="ignore"):
            disparity = fb / z  # inf where there is no surface; such pixels never become valid
        cv2.randn(self._noise, 0.0, p.subpixel_sigma_px)
        if p.correlation_px > 0:
            disparity += self._correlate(self._noise)
        else:
            disparity += self._noise
        inv_step = np.float32(1.0 / p.subpixel_step_px)
        disparity *= inv_step
        np.rint(disparity, out=disparity)
        with np.errstate(divide="ignore"):
            noisy = (fb * inv_step) / disparity
        valid = cv2.inRange(noisy, p.min_depth_m, p.max_depth_m)
        valid &= cv2.inRange(z, p.min_depth_m, p.max_depth_m)
        valid[self._occlusion_shadow(z)] = 0
        # uniform draws in [0, 65536) from OpenCV's RNG, seeded from our Generator above
        cv2.randu(self._uniform, 0, 65536)
        valid[self._uniform < int(p.speckle_dropout * 65536)] = 0
        dark_draw = None
        if with_color and p.dark_dropout > 0:
            dark_draw = np.empty_like(self._uniform)
            cv2.randu(dark_draw, 0, 65536)
        if p.grazing_start_deg < 90.0:
            cv2.randu(self._uniform, 0, 65536)
            valid[self._uniform < self._grazing_dropout(depth_m.astype(np.float32, copy=False)) * 65536] = 0
        noisy *= np.float32(p.depth_scale)
        noisy += np.float32(0.5)

        def finish(rgb: np.ndarray | None) -> np.ndarray:
            if dark_draw is not None and rgb is not None:
                dark = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY) < p.dark_threshold
                valid[dark & (dark_draw < int(p.dark_dropout * 65536))] = 0
            noisy[valid == 0] = 0.0
            return noisy.astype(np.uint16)

        return finish

    def _correlate(self, noise: np.ndarray) -> np.ndarray:
        """White noise blurred by a Gaussian of `correlation_px`, rescaled so each pixel keeps its σ."""
        sigma = self.params.correlation_px
        size = 2 * int(np.ceil(3 * sigma)) + 1
        kernel = cv2.getGaussianKernel(size, sigma).ravel()
        gain = np.float32(1.0 / float(np.sum(kernel**2)))  # 2-D: Σk² = (Σk₁²)², so σ scales by Σk₁²
        return cv2.GaussianBlur(noise, (size, size), sigma, borderType=cv2.BORDER_REFLECT) * gain

    def _grazing_dropout(self, z: np.ndarray) -> np.ndarray:
        """Per-pixel dropout probability from the incidence angle of the viewing ray on the surface.

        With P(u, v) = z·(x, y, 1), x = (u − cx)/f, the surface normal is ∝ (−z_u, −z_v, x·z_u + y·z_v + z/f)
        and its dot product with the ray (x, y, 1) is z/f (per pixel, z_u = ∂z/∂u)."""
        p = self.params
        f = self._focal_color
        z_u = cv2.Sobel(z, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
        z_v = cv2.Sobel(z, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
        n_z = self._ray_x * z_u + self._ray_y * z_v + z / f
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = (z / f) / np.sqrt((z_u**2 + z_v**2 + n_z**2) * self._ray_norm2)
        angle = np.degrees(np.arccos(np.clip(np.nan_to_num(cos, nan=1.0), 0.0, 1.0)))
        ramp = max(p.grazing_full_deg - p.grazing_start_deg, 1e-6)
        return np.clip((angle - p.grazing_start_deg) / ramp, 0.0, 1.0).astype(np.float32)

    def _flying_pixels(self, z: np.ndarray) -> np.ndarray:
        """A share of the pixels at a depth edge take a depth uniformly between the nearest and the farthest
        surface of their 3×3 neighbourhood (edges against the sky, depth 0, keep their depth)."""
        p = self.params
        near = cv2.erode(z, np.ones((3, 3), np.uint8))
        far = cv2.dilate(z, np.ones((3, 3), np.uint8))
        edge = (near > 0) & (far - near > p.edge_jump_fraction * near)
        cv2.randu(self._uniform, 0, 65536)
        flying = edge & (self._uniform < int(p.flying_pixel_fraction * 65536))
        mix = self._rng.random(int(flying.sum()), dtype=np.float32)
        out = z.copy()
        out[flying] = near[flying] + mix * (far[flying] - near[flying])
        return out

    def _occlusion_shadow(self, z: np.ndarray) -> np.ndarray:
        """Background pixels left of a foreground edge, which the right imager cannot see.

        With depth referenced to the left imager, a pixel at column x is occluded when a pixel k columns
        to its right has a disparity larger by at least k (it lands on the same right-image column).
        Computed at half resolution (disparities halved accordingly).
        """
        small = z[::2, ::2]
        with np.errstate(divide="ignore"):
            disp = np.where(small > 0, self._fb_color / 2 / np.maximum(small, 1e-3), 0).astype(np.float32)
        shadow = np.zeros(disp.shape, bool)
        for k in range(1, 15):
            shadow[:, :-k] |= disp[:, k:] - disp[:, :-k] >= k
        return cv2.resize(shadow.astype(np.uint8), (z.shape[1], z.shape[0]), interpolation=cv2.INTER_NEAREST) > 0
