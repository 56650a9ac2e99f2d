"""Photoreal-lite colour effects, applied to the FLAT render as image processing (OpenCV, float32).

The pipeline runs in linear light, in the order a camera forms an image:
lens (distortion, vignetting) → exposure (auto-exposure picks exposure time, then analog gain) →
motion during the exposure (motion blur, rolling shutter) → sensor (Poisson–Gaussian noise) →
ISP (tone curve / gamma, optional JPEG-like compression). Each effect can be switched off; all
randomness comes from one numpy Generator seeded by the camera's seed.

Default set: auto_exposure, motion_blur, noise, vignetting, tone.
Optional: rolling_shutter, distortion, jpeg.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from skytwin.core.errors import RenderError
from skytwin.core.measurements import Intrinsics

DEFAULT_EFFECTS = ("auto_exposure", "motion_blur", "noise", "vignetting", "tone")
OPTIONAL_EFFECTS = ("rolling_shutter", "distortion", "jpeg")
ALL_EFFECTS = DEFAULT_EFFECTS + OPTIONAL_EFFECTS


def validate_effects(effects) -> tuple[str, ...]:
    """Normalise an effect list ("default", "all", "none" or names); unknown names raise RenderError."""
    if isinstance(effects, str):
        effects = {"default": DEFAULT_EFFECTS, "all": ALL_EFFECTS, "none": ()}.get(effects, (effects,))
    effects = tuple(effects)
    unknown = [e for e in effects if e not in ALL_EFFECTS]
    if unknown:
        raise RenderError(f"unknown camera effect(s) {unknown}; known: {list(ALL_EFFECTS)}")
    return effects


@dataclass(frozen=True)
class EffectParams:
    """Camera constants. Defaults are a D435-class colour sensor (OV2740-like, 1.4 µm pixels)."""

    nominal_exposure_s: float = 0.002  # exposure that renders the baked scene at its authored brightness
    min_exposure_s: float = 0.0002
    max_exposure_s: float = 0.020  # the frame period at 20 Hz caps it (minus readout margin)
    max_gain: float = 8.0
    target_mean: float = 0.10  # auto-exposure target: mean linear luminance of the frame
    ae_time_constant_s: float = 0.15
    full_well_e: float = 4500.0  # electrons at saturation (small pixel)
    read_noise_e: float = 3.0
    vignetting_strength: float = 0.35  # relative fall-off at the image corner (cos⁴-like)
    line_readout_s: float = 30e-6  # rolling shutter: 480 rows × 30 µs ≈ 14 ms
    jpeg_quality: int = 85
    distortion_coefficients: tuple[float, ...] = (-0.055, 0.065, 0.0005, -0.0003, -0.02)  # k1 k2 p1 p2 k3


@dataclass(frozen=True)
class CameraMotion:
    """Camera motion during the exposure, in the optical frame: linear [m/s] and angular [rad/s]."""

    linear_velocity: np.ndarray
    angular_velocity: np.ndarray


@dataclass(frozen=True)
class ExposureReport:
    exposure_s: float
    gain: float
    blur_px: float


_SRGB_TO_LINEAR = np.where(
    (x := np.arange(256) / 255.0) <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4
).astype(np.float32)


def _tone_lut(size: int = 4096) -> np.ndarray:
    """Linear → display LUT: a soft filmic shoulder, then the sRGB transfer curve."""
    x = np.linspace(0.0, 1.5, size)
    shoulder = x / (1.0 + 0.12 * x * x)  # gently compresses highlights instead of clipping
    shoulder /= shoulder.max()
    y = np.where(shoulder <= 0.0031308, 12.92 * shoulder, 1.055 * np.power(shoulder, 1 / 2.4) - 0.055)
    return np.clip(y * 255.0 + 0.5, 0, 255).astype(np.uint8)


class ColorPipeline:
    """Stateful colour effects for one camera (auto-exposure adapts over frames)."""

    def __init__(self, intrinsics: Intrinsics, effects=DEFAULT_EFFECTS, seed: int = 0,
                 params: EffectParams | None = None) -> None:
        self.intrinsics = intrinsics
        self.effects = frozenset(validate_effects(effects))
        self.params = params or EffectParams()
        self._rng = np.random.default_rng([seed, 0xC010])
        self._tone = _tone_lut()
        self._exposure_s = self.params.nominal_exposure_s
        self._last_t: float | None = None
        h, w = intrinsics.height, intrinsics.width
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx - intrinsics.cx) / intrinsics.fx) ** 2 + ((yy - intrinsics.cy) / intrinsics.fy) ** 2
        corner_r2 = max(((0 - intrinsics.cx) / intrinsics.fx) ** 2 + ((0 - intrinsics.cy) / intrinsics.fy) ** 2,
                        ((w - intrinsics.cx) / intrinsics.fx) ** 2 + ((h - intrinsics.cy) / intrinsics.fy) ** 2)
        falloff = 1.0 / (1.0 + r2) ** 2  # cos⁴ law
        corner = 1.0 / (1.0 + corner_r2) ** 2
        strength = self.params.vignetting_strength
        vignette = 1.0 - strength * (1.0 - falloff) / (1.0 - corner)
        self._vignette = cv2.merge([vignette.astype(np.float32)] * 3)
        from skytwin.core.camera_model import CameraModel

        # rolling shutter: each row's readout time, from the camera model once; per frame only the flow changes
        self._readout_s = CameraModel(intrinsics).readout_time_map(self.params.line_readout_s)
        self._grid_x, self._grid_y = xx, yy
        self._x_norm = ((xx - intrinsics.cx) / intrinsics.fx).astype(np.float32)
        self._y_norm = ((yy - intrinsics.cy) / intrinsics.fy).astype(np.float32)
        self._xy_norm = self._x_norm * self._y_norm
        self._noise = np.empty((h, w, 3), np.float32)

    @property
    def exposure_s(self) -> float:
        return self._exposure_s

    def _auto_exposure(self, linear: np.ndarray, t: float) -> tuple[float, float]:
        """Exposure time [s] and analog gain for this frame from the previous frames' brightness."""
        p = self.params
        small = cv2.resize(linear, (40, 30), interpolation=cv2.INTER_AREA)
        luminance = float((small @ np.array([0.2126, 0.7152, 0.0722], np.float32)).mean())
        # brightness at nominal exposure → exposure that would hit the target
        wanted = p.nominal_exposure_s * p.target_mean / max(luminance, 1e-4)
        dt = 0.05 if self._last_t is None else max(t - self._last_t, 1e-3)
        alpha = 1.0 if self._last_t is None else 1.0 - np.exp(-dt / p.ae_time_constant_s)
        total = float(np.exp((1 - alpha) * np.log(self._exposure_total()) + alpha * np.log(wanted)))
        self._last_t = t
        exposure = float(np.clip(total, p.min_exposure_s, p.max_exposure_s))
        gain = float(np.clip(total / exposure, 1.0, p.max_gain))
        self._exposure_s, self._gain = exposure, gain
        return exposure, gain

    def _exposure_total(self) -> float:
        return self._exposure_s * getattr(self, "_gain", 1.0)

    def _blur(self, linear: np.ndarray, motion: CameraMotion | None, exposure_s: float, depth_m: np.ndarray,
              ) -> tuple[np.ndarray, float]:
        """Global linear motion blur from the image-centre optical flow over the exposure time."""
        if motion is None:
            return linear, 0.0
        flow = self._centre_flow(motion, depth_m) * exposure_s
        length = float(np.hypot(*flow))
        if length < 0.7:
            return linear, length
        n = int(np.ceil(length)) | 1
        kernel = np.zeros((n, n), np.float32)
        c = n // 2
        for s in np.linspace(-0.5, 0.5, 4 * n):
            kernel[int(round(c + s * flow[1])), int(round(c + s * flow[0]))] += 1.0
        kernel /= kernel.sum()
        return cv2.filter2D(linear, -1, kernel, borderType=cv2.BORDER_REFLECT), length

    def _centre_flow(self, motion: CameraMotion, depth_m: np.ndarray) -> np.ndarray:
        """Image-centre flow [px/s] of a static scene seen by a moving camera (optical frame)."""
        valid = depth_m[::8, ::8]
        valid = valid[valid > 0]
        z = float(np.median(valid)) if valid.size else 20.0
        v = np.asarray(motion.linear_velocity, float)
        w = np.asarray(motion.angular_velocity, float)
        fx, fy = self.intrinsics.fx, self.intrinsics.fy
        return np.array([fx * (-w[1] - v[0] / z), fy * (w[0] - v[1] / z)])

    def _flow_field(self, motion: CameraMotion, depth_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-pixel flow [px/s] of a static scene seen by a moving camera: the instantaneous motion field
        (Longuet-Higgins & Prazdny 1980) at each pixel's normalised coordinates and depth, optical frame.
        Pixels without depth (sky) are at infinity: only the rotation moves them."""
        v = np.asarray(motion.linear_velocity, np.float32)
        w = np.asarray(motion.angular_velocity, np.float32)
        x, y, xy = self._x_norm, self._y_norm, self._xy_norm
        inverse_z = np.divide(1.0, depth_m, out=np.zeros(depth_m.shape, np.float32), where=depth_m > 0)
        dx = (x * v[2] - v[0]) * inverse_z + xy * w[0] - (1.0 + x * x) * w[1] + y * w[2]
        dy = (y * v[2] - v[1]) * inverse_z + (1.0 + y * y) * w[0] - xy * w[1] - x * w[2]
        return np.float32(self.intrinsics.fx) * dx, np.float32(self.intrinsics.fy) * dy

    def _rolling_shutter(self, linear: np.ndarray, motion: CameraMotion | None, depth_m: np.ndarray) -> np.ndarray:
        """Row r is read `line_readout_s` later than row r−1: each row shows the scene where the image flow has
        carried it by that row's readout time τ (the middle row at the stamp), so the content at p sits at
        p + flow(p)·τ(r), with each pixel's own flow (a roll or a near object skews the image unevenly).
        `cv2.remap` pulls, hence the minus: dst(p) = src(p − flow·τ) to first order."""
        if motion is None:
            return linear
        flow_x, flow_y = self._flow_field(motion, depth_m)
        delay = self._readout_s
        map_x = self._grid_x - flow_x * delay
        map_y = self._grid_y - flow_y * delay
        return cv2.remap(linear, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    def apply(self, rgb: np.ndarray, depth_m: np.ndarray, t: float,
              motion: CameraMotion | None = None) -> tuple[np.ndarray, ExposureReport]:
        """Colour effects on a clean uint8 render; returns the camera image and its exposure."""
        fx = self.effects
        linear = cv2.LUT(rgb, _SRGB_TO_LINEAR)
        p = self.params
        if "auto_exposure" in fx:
            exposure, gain = self._auto_exposure(linear, t)
        else:
            exposure, gain = p.nominal_exposure_s, 1.0
        scale = exposure * gain / p.nominal_exposure_s
        blur_px = 0.0
        if "motion_blur" in fx:
            linear, blur_px = self._blur(linear, motion, exposure, depth_m)
        if "rolling_shutter" in fx:
            linear = self._rolling_shutter(linear, motion, depth_m)
        if "vignetting" in fx:
            linear = cv2.multiply(linear, self._vignette, scale=scale)
        elif scale != 1.0:
            linear = linear * np.float32(scale)
        if "noise" in fx:
            # Poisson–Gaussian (Foi et al. 2008): var = signal/(electrons per unit) + read²; gain amplifies both
            electrons = p.full_well_e / gain
            read_variance = (p.read_noise_e / electrons) ** 2
            variance = cv2.addWeighted(linear, 1.0 / electrons, linear, 0.0, read_variance)
            self._fill_noise()
            linear = cv2.add(linear, cv2.multiply(cv2.sqrt(variance), self._noise))
        if "tone" in fx:
            index = np.clip(linear * ((len(self._tone) - 1) / 1.5), 0, len(self._tone) - 1).astype(np.uint16)
            out = np.take(self._tone, index)
        else:
            out = np.clip(np.power(np.clip(linear, 0, 1), 1 / 2.2) * 255 + 0.5, 0, 255).astype(np.uint8)
        if "jpeg" in fx:
            ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, p.jpeg_quality])
            out = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
        return out, ExposureReport(exposure, gain, blur_px)

    def _fill_noise(self) -> None:
        """Standard normal noise from our seeded Generator, via OpenCV's fast RNG seeded from it."""
        cv2.setRNGSeed(int(self._rng.integers(0, 2**31 - 1)))
        cv2.randn(self._noise, 0.0, 1.0)
