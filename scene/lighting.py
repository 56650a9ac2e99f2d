"""Baked lighting: sun + sky ambient + contact shadows, computed once into per-vertex colours.

The renderer then draws unlit (pyrender FLAT: texture × vertex colour), which is 5–10× cheaper
than lit PBR on llvmpipe (docs/DESIGN.md) and still looks lit. Shadows are found by casting each vertex's
ray towards the sun against the layout's boxes (slab test) and tree crowns (spheres).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skytwin.scene.layout import PlaygroundLayout

SUN_RGB = np.array([1.0, 0.95, 0.86])  # warm direct light
SKY_RGB = np.array([0.78, 0.84, 0.98])  # cool ambient from the sky dome
SUN_WEIGHT = 0.55
SKY_WEIGHT = 0.47


@dataclass(frozen=True)
class Lighting:
    """Colour and weight of the two baked light sources (linear RGB multipliers, dimensionless).

    The defaults are the module constants (a clear early afternoon); a time-of-day variant changes them
    together with the layout's sun direction. The sun's direction itself lives in the layout.
    """

    sun_rgb: tuple[float, float, float] = tuple(float(c) for c in SUN_RGB)
    sun_weight: float = SUN_WEIGHT
    sky_rgb: tuple[float, float, float] = tuple(float(c) for c in SKY_RGB)
    sky_weight: float = SKY_WEIGHT


def sun_visibility(points: np.ndarray, layout: PlaygroundLayout, normals: np.ndarray | None = None) -> np.ndarray:
    """1 where a point sees the sun, 0 where a box or a tree crown is in the way (N points)."""
    sun = np.asarray(layout.sun_direction_world, float)
    origins = points + (normals * 0.02 if normals is not None else 0.0) + sun * 0.02
    lit = np.ones(len(points), bool)
    for b in layout.boxes:
        if b.kind in ("fence", "goal", "pole") and b.size[2] > 0 and min(b.size[:2]) < 0.5:
            continue  # thin posts and wire mesh cast negligible shadows at the bake resolution
        c, s = np.cos(-b.yaw_rad), np.sin(-b.yaw_rad)
        R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        o = (origins - np.asarray(b.center)) @ R.T
        d = R @ sun
        half = np.asarray(b.size) / 2
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-half - o) / d
            t2 = (half - o) / d
        tmin = np.nanmax(np.minimum(t1, t2), axis=1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=1)
        lit &= ~((tmax >= np.maximum(tmin, 0.0)) & (tmax > 0))
    for tree in layout.trees:
        center = np.array([tree.x, tree.y, tree.trunk_height_m + tree.crown_radius_m * 0.8])
        oc = origins - center
        b_ = oc @ sun
        c_ = np.einsum("ij,ij->i", oc, oc) - (tree.crown_radius_m * 0.9) ** 2
        disc = b_ * b_ - c_
        lit &= ~((disc > 0) & (-b_ + np.sqrt(np.maximum(disc, 0)) > 0) & (c_ > 0))
    return lit.astype(float)


def bake_vertex_colors(positions: np.ndarray, normals: np.ndarray, layout: PlaygroundLayout,
                       ao: np.ndarray | None = None, albedo_variation: np.ndarray | None = None,
                       lighting: Lighting | None = None) -> np.ndarray:
    """Per-vertex RGB multipliers in [0, 1]: ambient·AO + sun·max(0, n·s)·visibility.

    `lighting` sets the sun and sky colours and weights (None = the defaults, `Lighting()`).
    """
    lighting = lighting or Lighting()
    sun_rgb, sky_rgb = np.asarray(lighting.sun_rgb, float), np.asarray(lighting.sky_rgb, float)
    sun = np.asarray(layout.sun_direction_world, float)
    lambert = np.clip(normals @ sun, 0.0, 1.0)
    visible = sun_visibility(positions, layout, normals)
    ao = np.ones(len(positions)) if ao is None else ao
    # vertical faces see half the sky, the ground all of it
    sky_view = 0.75 + 0.25 * normals[:, 2]
    light = ((lighting.sky_weight * (ao * sky_view))[:, None] * sky_rgb
             + (lighting.sun_weight * lambert * visible)[:, None] * sun_rgb)
    if albedo_variation is not None:
        light = light * albedo_variation[:, None]
    return np.clip(light, 0.0, 1.0)


def ground_occlusion(points: np.ndarray, layout: PlaygroundLayout, reach_m: float = 3.0) -> np.ndarray:
    """Ambient occlusion on the ground near walls: darker within `reach_m` of a tall box's footprint."""
    ao = np.ones(len(points))
    for b in layout.boxes:
        if b.size[2] < 1.0 or b.kind in ("pole", "fence", "goal"):
            continue
        c, s = np.cos(-b.yaw_rad), np.sin(-b.yaw_rad)
        local = (points[:, :2] - np.asarray(b.center[:2])) @ np.array([[c, -s], [s, c]]).T
        outside = np.maximum(np.abs(local) - np.asarray(b.size[:2]) / 2, 0.0)
        dist = np.linalg.norm(outside, axis=1)
        ao = np.minimum(ao, 0.55 + 0.45 * np.clip(dist / reach_m, 0.0, 1.0))
    return ao
