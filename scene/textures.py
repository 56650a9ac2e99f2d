"""Procedural, tileable textures: grass, track, asphalt, brick façade, concrete, foliage, bark, ...

Everything is numpy + OpenCV, deterministic from a seed, and cached as PNG outside git (in
`$SKYTWIN_CACHE` or `~/.cache/skytwin`). Textures carry the detail (the triangle budget is small):
multi-octave structure from 1 cm to 2 m so FAST/ORB finds repeatable corners from 3 m to 40 m
altitude. Colours are display-space sRGB; lighting is baked separately into vertex colours.
"""

from __future__ import annotations

import errno
import hashlib
import os
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from skytwin.core.errors import SceneError

TEXTURE_VERSION = 4  # bump when a generator changes, so caches rebuild


class UnknownTextureError(SceneError, KeyError):
    """A texture name that is not in TEXTURE_SPECS (a KeyError too, for callers that caught that)."""

    def __str__(self) -> str:  # KeyError's repr-quoting would wrap the one-line message in quotes
        return str(self.args[0]) if self.args else ""


class TextureCacheError(SceneError, OSError):
    """The texture cache folder cannot be written."""


#: name → (pixels, metres covered by one tile along u and v)
TEXTURE_SPECS: dict[str, tuple[tuple[int, int], tuple[float, float]]] = {
    "grass": ((2048, 2048), (8.0, 8.0)),
    "track": ((1024, 1024), (4.0, 9.76)),
    "asphalt": ((1024, 1024), (4.0, 4.0)),
    "facade": ((1024, 1024), (4.0, 3.5)),
    "concrete": ((512, 512), (4.0, 4.0)),
    "foliage": ((512, 512), (2.5, 2.5)),
    "bark": ((256, 256), (1.0, 1.0)),
    "seats": ((512, 512), (2.0, 0.9)),
    "fence": ((256, 256), (2.0, 1.6)),
    "paint": ((128, 128), (1.0, 1.0)),
    "wood": ((256, 256), (1.8, 0.45)),
    "metal": ((128, 128), (1.0, 1.0)),
    "cone": ((128, 128), (1.0, 1.0)),
}


def cache_dir() -> Path:
    """Where generated assets live (never in git): $SKYTWIN_CACHE or ~/.cache/skytwin."""
    root = os.environ.get("SKYTWIN_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "skytwin")
    return Path(root)


def tileable_noise(rng: np.random.Generator, size: tuple[int, int], cells: int) -> np.ndarray:
    """Smooth noise in [-1, 1]-ish (float32, H×W) that wraps at the edges, with `cells` features per side."""
    h, w = size
    grid = rng.standard_normal((cells, cells)).astype(np.float32)
    pad = 2
    padded = np.pad(grid, pad, mode="wrap")
    cell_h, cell_w = h / cells, w / cells
    big = cv2.resize(padded, (int(round(cell_w * (cells + 2 * pad))), int(round(cell_h * (cells + 2 * pad)))),
                     interpolation=cv2.INTER_CUBIC)
    y0, x0 = int(round(pad * cell_h)), int(round(pad * cell_w))
    return big[y0:y0 + h, x0:x0 + w]


def fractal_noise(rng: np.random.Generator, size: tuple[int, int], octaves: list[tuple[int, float]]) -> np.ndarray:
    """Sum of tileable noise octaves given as (cells, amplitude)."""
    out = np.zeros(size, np.float32)
    for cells, amplitude in octaves:
        out += amplitude * tileable_noise(rng, size, cells)
    return out


def _colorize(base_rgb, variation: np.ndarray, gain_rgb) -> np.ndarray:
    img = np.asarray(base_rgb, np.float32)[None, None, :] + variation[..., None] * np.asarray(gain_rgb, np.float32)
    return np.clip(img, 0, 255)


def _speckle(rng: np.random.Generator, size: tuple[int, int], density: float) -> np.ndarray:
    """Sparse random dots (float32 0/1) that wrap, for granules, flowers, aggregate."""
    mask = (rng.random(size) < density).astype(np.float32)
    return mask


def _grass(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    """Mown grass, 4 mm per texel: colour patches (0.5–2 m), clumps with dark gaps (2–10 cm), blades,
    clover, daisies, leaves and worn earth with ragged edges — corners at every scale from 3 to 40 m."""
    h, w = size
    large = fractal_noise(rng, size, [(4, 1.0), (8, 0.6), (16, 0.5)])
    clumps = fractal_noise(rng, size, [(48, 0.6), (96, 0.6), (192, 0.4)])
    fine = fractal_noise(rng, size, [(384, 0.5), (768, 0.4)])
    img = _colorize((74, 112, 44), large, (12, 16, 7))
    img += _colorize((0, 0, 0), clumps, (14, 20, 8))
    img += _colorize((0, 0, 0), fine, (14, 18, 9))
    # dark gaps between clumps (shadowed soil), crisp-edged
    gaps = (clumps + 0.5 * fine < -1.05).astype(np.float32)
    img *= 1.0 - 0.3 * gaps[..., None]
    # worn earth with ragged edges: corners visible from tens of metres
    worn_field = fractal_noise(rng, size, [(12, 1.0), (24, 0.5), (96, 0.35), (192, 0.25)])
    worn = (worn_field > 1.45).astype(np.float32)
    earth = _colorize((120, 100, 66), fine + 0.5 * clumps, (18, 15, 10))
    img = img * (1 - worn[..., None]) + worn[..., None] * earth
    # blades: short random strokes, dark and light
    canvas = np.zeros((h, w), np.float32)
    n = int(h * w / 200)
    xs, ys = rng.integers(0, w, n), rng.integers(0, h, n)
    angles = rng.uniform(0, np.pi, n)
    lengths = rng.uniform(4, 12, n)
    shades = rng.choice([-1.0, 1.0], n) * rng.uniform(0.5, 1.0, n)
    x2 = (xs + lengths * np.cos(angles)).astype(int)
    y2 = (ys + lengths * np.sin(angles)).astype(int)
    for i in range(n):
        cv2.line(canvas, (int(xs[i]), int(ys[i])), (int(x2[i]), int(y2[i])), float(shades[i]), 1, cv2.LINE_AA)
    img += canvas[..., None] * np.array([14, 19, 9], np.float32)
    # clover clusters (≈ 10 cm), daisies and fallen leaves (2–5 cm)
    clover = (tileable_noise(rng, size, 160) > 1.9).astype(np.float32)
    img = img * (1 - 0.35 * clover[..., None]) + 0.35 * clover[..., None] * np.array([150, 190, 110], np.float32)
    for density, radius, colour in ((0.00025, 3, (240, 238, 215)), (0.0001, 3, (236, 206, 60)),
                                    (0.00015, 5, (112, 80, 44)), (0.00006, 7, (150, 140, 120))):
        dots = cv2.dilate(_speckle(rng, size, density), cv2.getStructuringElement(cv2.MORPH_ELLIPSE,
                                                                                  (radius, radius)))
        img = img * (1 - dots[..., None]) + dots[..., None] * np.array(colour, np.float32)
    return img


def _track(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    """Red polyurethane: u along the running direction, v across 8 lanes with 5 cm white lines."""
    h, w = size  # rows = across lanes (v), cols = along track (u)
    granules = fractal_noise(rng, size, [(256, 0.5), (512, 0.6)])
    wear = fractal_noise(rng, size, [(4, 0.6), (16, 0.5), (64, 0.3)])
    img = _colorize((168, 58, 48), wear, (14, 6, 5)) + _colorize((0, 0, 0), granules, (18, 8, 7))
    dots = cv2.dilate(_speckle(rng, size, 0.004), np.ones((2, 2), np.uint8))
    img = img * (1 - 0.5 * dots[..., None]) + 0.5 * dots[..., None] * np.array([60, 30, 28], np.float32)
    lane_px = h / 8.0
    line_px = max(2, int(round(0.05 / 9.76 * h)))
    line = np.zeros(h, np.float32)
    for k in range(9):
        c = int(round(k * lane_px))
        line[max(0, c - line_px // 2): c + (line_px + 1) // 2] = 1.0
    line_mask = np.repeat(line[:, None], w, axis=1)
    chipped = (fractal_noise(rng, size, [(128, 1.0)]) > 1.5).astype(np.float32)
    line_mask *= 1 - 0.7 * chipped
    white = _colorize((236, 232, 226), granules, (6, 6, 6))
    return img * (1 - line_mask[..., None]) + line_mask[..., None] * white


def _asphalt(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    aggregate = fractal_noise(rng, size, [(256, 0.6), (512, 0.6)])
    stains = fractal_noise(rng, size, [(4, 1.0), (8, 0.5)])
    img = _colorize((92, 92, 94), stains, (10, 10, 10)) + _colorize((0, 0, 0), aggregate, (16, 16, 16))
    stones = cv2.dilate(_speckle(rng, size, 0.003), np.ones((3, 3), np.uint8))
    img = img * (1 - stones[..., None]) + stones[..., None] * np.array([150, 148, 142], np.float32)
    cracks = np.zeros(size, np.float32)
    for _ in range(6):
        pts = np.cumsum(rng.normal(0, 12, (30, 2)), axis=0) + rng.uniform(0, size[0], 2)
        pts = np.mod(pts, size[0]).astype(np.int32)
        cv2.polylines(cracks, [pts], False, 1.0, 1, cv2.LINE_AA)
    return img * (1 - 0.6 * cracks[..., None])


def _facade(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    """One bay of a school façade: brick wall, a window with frame and sill, per 4 m × 3.5 m."""
    h, w = size
    img = np.zeros((h, w, 3), np.float32)
    brick_h, brick_w = h / 3.5 * 0.075, w / 4.0 * 0.24  # 7.5 cm courses, 24 cm bricks (with mortar)
    rows = int(np.ceil(h / brick_h))
    tint = fractal_noise(rng, size, [(8, 0.6), (32, 0.4)])
    base = _colorize((150, 78, 58), tint, (12, 8, 6))
    mortar = np.array([182, 176, 166], np.float32)
    img[:] = mortar
    for r in range(rows):
        y0, y1 = int(r * brick_h), int((r + 1) * brick_h) - 2
        offset = (brick_w / 2) * (r % 2)
        cols = int(np.ceil(w / brick_w)) + 1
        shades = rng.uniform(0.82, 1.12, cols)
        for c in range(cols):
            x0 = int(c * brick_w - offset)
            x1 = int(x0 + brick_w) - 2
            xa, xb = max(0, x0), min(w, x1)
            if xb > xa and y1 > y0:
                img[y0:y1, xa:xb] = base[y0:y1, xa:xb] * shades[c]
    # window: 2.4 m × 1.8 m, sill at 0.9 m (v counts from the top of the bay downwards)
    wx0, wx1 = int(w * 0.8 / 4.0), int(w * 3.2 / 4.0)
    wy0, wy1 = int(h * (3.5 - 2.7) / 3.5), int(h * (3.5 - 0.9) / 3.5)
    frame = int(w * 0.06 / 4.0)
    img[wy0 - frame:wy1 + frame, wx0 - frame:wx1 + frame] = (228, 228, 224)
    sky = np.linspace(0, 1, wy1 - wy0, dtype=np.float32)[:, None, None]
    glass = (1 - sky) * np.array([120, 150, 175], np.float32) + sky * np.array([45, 60, 78], np.float32)
    img[wy0:wy1, wx0:wx1] = glass
    mid = (wx0 + wx1) // 2
    img[wy0:wy1, mid - frame // 2: mid + frame // 2] = (228, 228, 224)
    transom = wy0 + (wy1 - wy0) // 3
    img[transom - frame // 2: transom + frame // 2, wx0:wx1] = (228, 228, 224)
    img[wy1 + frame: wy1 + 3 * frame, wx0 - 2 * frame: wx1 + 2 * frame] = (200, 196, 188)  # sill
    return img


def _concrete(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    n = fractal_noise(rng, size, [(4, 0.8), (16, 0.5), (64, 0.4), (256, 0.5)])
    img = _colorize((150, 150, 146), n, (14, 14, 13))
    pores = cv2.dilate(_speckle(rng, size, 0.002), np.ones((2, 2), np.uint8))
    return img * (1 - 0.35 * pores[..., None])


def _foliage(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    leaves = fractal_noise(rng, size, [(16, 0.7), (48, 0.8), (128, 0.6)])
    img = _colorize((52, 86, 38), leaves, (16, 24, 12))
    gaps = (leaves < -1.0).astype(np.float32)
    img = img * (1 - 0.6 * gaps[..., None])
    highlights = (leaves > 1.1).astype(np.float32)
    return img * (1 - highlights[..., None]) + highlights[..., None] * np.array([110, 150, 70], np.float32)


def _bark(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    h, w = size
    ridges = tileable_noise(rng, (h, w), 16)
    stretched = cv2.resize(tileable_noise(rng, (h // 8, w), 32), (w, h))
    return _colorize((92, 72, 56), ridges * 0.5 + stretched, (18, 14, 11))


def _seats(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    """Concrete step with a row of blue plastic seats (one tile = 2 m × 0.9 m)."""
    h, w = size
    img = _concrete(rng, size)
    seat_w = w / 4
    for k in range(4):
        x0 = int(k * seat_w + seat_w * 0.12)
        x1 = int((k + 1) * seat_w - seat_w * 0.12)
        img[int(h * 0.15): int(h * 0.75), x0:x1] = (38, 74, 160)
        img[int(h * 0.15): int(h * 0.22), x0:x1] = (28, 52, 120)
    return img


def _fence(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    h, w = size
    img = np.empty((h, w, 3), np.float32)
    img[:] = (120, 142, 110)  # what shows through: hedge-like blur
    yy, xx = np.mgrid[0:h, 0:w]
    pitch = w / 2.0 * 0.06  # 6 cm diamond mesh
    d1 = np.mod(xx + yy, pitch) < 2
    d2 = np.mod(xx - yy, pitch) < 2
    img[d1 | d2] = (40, 58, 44)
    img[: h // 40] = img[-h // 40:] = (34, 48, 38)
    return img


def _flat(color, spread: float) -> Callable[[np.random.Generator, tuple[int, int]], np.ndarray]:
    def make(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
        return _colorize(color, fractal_noise(rng, size, [(8, 0.6), (32, 0.4)]), (spread, spread, spread))

    return make


def _wood(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    h, w = size
    grain = cv2.resize(tileable_noise(rng, (h, w // 8), 16), (w, h))
    img = _colorize((140, 98, 62), grain, (16, 12, 8))
    for k in range(1, 4):
        img[int(k * h / 4) - 1: int(k * h / 4) + 1] *= 0.5  # gaps between slats
    return img


def _cone(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    h, w = size
    img = _flat((236, 96, 24), 8)(rng, size)
    img[int(h * 0.35): int(h * 0.55)] = (240, 240, 236)  # reflective band (v runs from the tip down)
    return img


GENERATORS: dict[str, Callable[[np.random.Generator, tuple[int, int]], np.ndarray]] = {
    "grass": _grass,
    "track": _track,
    "asphalt": _asphalt,
    "facade": _facade,
    "concrete": _concrete,
    "foliage": _foliage,
    "bark": _bark,
    "seats": _seats,
    "fence": _fence,
    "paint": _flat((238, 238, 234), 4),
    "wood": _wood,
    "metal": _flat((170, 172, 176), 6),
    "cone": _cone,
}


def generate_texture(name: str, seed: int) -> np.ndarray:
    """Generate texture `name` (uint8 H×W×3, RGB) for `seed`, without touching the cache."""
    (h, w), _ = TEXTURE_SPECS[name]
    rng = np.random.default_rng([seed, TEXTURE_VERSION, int(hashlib.sha1(name.encode()).hexdigest()[:8], 16)])
    return np.clip(GENERATORS[name](rng, (h, w)) + 0.5, 0, 255).astype(np.uint8)


def _generator_digest(name: str) -> str:
    """Hash of the generator's source, so editing a generator invalidates its cached PNGs."""
    import inspect

    source = inspect.getsource(GENERATORS[name]) if GENERATORS[name].__name__ != "make" else repr(name)
    helpers = "".join(inspect.getsource(f) for f in (tileable_noise, fractal_noise, _colorize, _speckle))
    return hashlib.sha1((source + helpers).encode()).hexdigest()[:10]


def load_texture(name: str, seed: int, use_cache: bool = True) -> np.ndarray:
    """Texture `name` for `seed`, from the on-disk cache when present (written atomically)."""
    if name not in TEXTURE_SPECS:
        raise UnknownTextureError(f"texture {name!r} (asked of load_texture): unknown; known: {sorted(TEXTURE_SPECS)}")
    path = cache_dir() / "textures" / f"v{TEXTURE_VERSION}-{_generator_digest(name)}" / f"{name}_{seed}.png"
    if use_cache and path.exists():
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is not None and bgr.shape[:2] == TEXTURE_SPECS[name][0]:
            return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    image = generate_texture(name, seed)
    if use_cache:
        tmp = path.with_suffix(f".{os.getpid()}.tmp.png")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            if not cv2.imwrite(str(tmp), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
                raise OSError(errno.EIO, "cv2.imwrite failed")
            os.replace(tmp, path)
        except OSError as error:
            raise TextureCacheError(f"texture cache {path.parent} (from $SKYTWIN_CACHE or ~/.cache/skytwin): "
                                    f"cannot write ({error.strerror or error})") from None
    return image
