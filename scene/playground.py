"""The meshed school playground: layout → low-poly meshes with baked lighting → glTF / MuJoCo.

`build_playground(seed)` returns a `Playground`: one merged `MeshPart` per material (so a render
is about a dozen draw calls), each with per-vertex baked light colours, plus the textures. The
same layout yields the MuJoCo collision world (`mujoco_geoms_xml`), so physics and pictures agree.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skytwin.core.errors import SceneError
from skytwin.scene.layout import PlaygroundLayout, generate_layout
from skytwin.scene.lighting import Lighting, bake_vertex_colors, ground_occlusion
from skytwin.scene.meshes import (
    MeshPart,
    box,
    ground_grid,
    icosphere_crown,
    line_strip,
    merge_parts,
    prism,
    quad,
    ring_strip,
)
from skytwin.scene.textures import TEXTURE_SPECS, load_texture

log = logging.getLogger(__name__)

TRIANGLE_BUDGET = 30_000  # docs/DESIGN.md: ≤ 30k triangles keeps FLAT RGB-D at ≥ 40 fps
LINE_WIDTH_M = 0.12  # football pitch line width (IFAB: ≤ 12 cm)
# Layers above the grass (z-offsets in metres), large enough for a 24-bit depth buffer at 100 m.
Z_PITCH, Z_ASPHALT, Z_TRACK, Z_LINES = 0.01, 0.01, 0.02, 0.03
MATERIAL_KIND = {"building": "facade", "stand": "seats", "goal": "paint", "pole": "metal", "fence": "metal",
                 "hedge": "foliage", "bench": "wood"}


@dataclass
class Playground:
    """Meshes per material with baked vertex colours (`colors` N×3 in [0, 1]), and the layout."""

    layout: PlaygroundLayout
    parts: dict[str, MeshPart]
    colors: dict[str, np.ndarray]
    texture_seed: int

    @property
    def triangle_count(self) -> int:
        return sum(p.triangle_count for p in self.parts.values())

    def texture(self, material: str) -> np.ndarray:
        return load_texture(material, self.texture_seed)


def _stadium(straight: float, radius: float, n_straight: int, n_bend: int) -> np.ndarray:
    """Stadium loop with a fixed point count per segment, so loops of different radii correspond."""
    half = straight / 2
    pts = []
    for x in np.linspace(-half, half, n_straight, endpoint=False):
        pts.append((x, -radius))
    for a in np.linspace(-np.pi / 2, np.pi / 2, n_bend, endpoint=False):
        pts.append((half + radius * np.cos(a), radius * np.sin(a)))
    for x in np.linspace(half, -half, n_straight, endpoint=False):
        pts.append((x, radius))
    for a in np.linspace(np.pi / 2, 3 * np.pi / 2, n_bend, endpoint=False):
        pts.append((-half + radius * np.cos(a), radius * np.sin(a)))
    pts.append(pts[0])
    return np.array(pts)


def _arc(center, radius: float, a0: float, a1: float, n: int = 24) -> np.ndarray:
    a = np.linspace(a0, a1, n)
    return np.column_stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)])


def _pitch_lines(length: float, width: float) -> list[np.ndarray]:
    """IFAB markings as polylines: boundary, halfway line, centre circle, boxes, arcs, spots."""
    hl, hw = length / 2, width / 2
    lines = [np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw], [-hl, -hw]]), np.array([[0, -hw], [0, hw]])]
    lines.append(_arc((0, 0), 9.15, 0, 2 * np.pi, 48))
    lines.append(_arc((0, 0), 0.15, 0, 2 * np.pi, 8))
    for s in (-1, 1):
        gx = s * hl
        for depth, half_w in ((16.5, 20.16), (5.5, 9.16)):
            lines.append(np.array([[gx, -half_w], [gx - s * depth, -half_w], [gx - s * depth, half_w], [gx, half_w]]))
        spot = (gx - s * 11.0, 0.0)
        lines.append(_arc(spot, 0.12, 0, 2 * np.pi, 8))
        half_angle = np.arccos(5.5 / 9.15)
        base = 0.0 if s < 0 else np.pi
        lines.append(_arc(spot, 9.15, base - half_angle, base + half_angle, 16))
        for cy in (-1, 1):
            start = np.arctan2(-cy, -s)
            lines.append(_arc((gx, cy * hw), 1.0, start - np.pi / 4, start + np.pi / 4, 6))
    return lines


def _albedo_variation(points: np.ndarray, seed: int, amplitude: float = 0.08) -> np.ndarray:
    """Smooth large-scale brightness variation (sums of plane waves) so tiled textures don't repeat visibly."""
    rng = np.random.default_rng([seed, 0xA1BE])
    out = np.ones(len(points))
    for _ in range(6):
        k = rng.uniform(0.02, 0.12) * np.array([np.cos(a := rng.uniform(0, 2 * np.pi)), np.sin(a)])
        out += amplitude / 3 * np.sin(points[:, :2] @ k + rng.uniform(0, 2 * np.pi))
    return out


def build_parts(layout: PlaygroundLayout) -> list[MeshPart]:
    """All mesh parts of the playground, before merging by material."""
    rng = np.random.default_rng([layout.seed, 0x3E5])
    parts: list[MeshPart] = []
    spec = TEXTURE_SPECS
    # ground: grass everywhere, the pitch on top with mowing stripes, asphalt courtyard north
    pl, pw = layout.pitch_size_m
    parts.append(ground_grid("grass", layout.ground_half_extent_m, 4.0, spec["grass"][1][0],
                             covered=lambda xy: _under_pitch_or_track(xy, layout)))
    stripe = pl / 20
    for k in range(20):
        x0 = -pl / 2 + k * stripe
        corners = [[x0, -pw / 2, Z_PITCH], [x0 + stripe, -pw / 2, Z_PITCH], [x0 + stripe, pw / 2, Z_PITCH],
                   [x0, pw / 2, Z_PITCH]]
        # subdivide along y so the baked light can vary (shadows of goals, AO) at 4 m
        ys = np.linspace(-pw / 2, pw / 2, 18)
        for y0, y1 in zip(ys[:-1], ys[1:], strict=True):
            c = np.array(corners, float)
            c[[0, 1], 1], c[[2, 3], 1] = y0, y1
            uv = c[:, :2] / spec["grass"][1][0]
            q = quad("grass", c, uv)
            q.ao = np.full(4, 1.0 if k % 2 == 0 else 0.9)  # mowing stripes: alternating brightness
            parts.append(q)
    parts.append(_courtyard(layout))
    # running track: ring between kerb and outer edge, u along the track, v across the 8 lanes
    inner = _stadium(layout.track_straight_m, layout.track_inner_radius_m, 40, 48)
    outer = _stadium(layout.track_straight_m, layout.track_outer_radius_m, 40, 48)
    mid = (inner + outer) / 2
    u = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(mid, axis=0), axis=1))]) / spec["track"][1][0]
    parts.append(ring_strip("track", outer, inner, u, Z_TRACK))
    # markings: pitch lines; finish line and staggered starts across the lanes
    for polyline in _pitch_lines(pl, pw):
        parts.append(line_strip("paint", polyline, LINE_WIDTH_M, Z_LINES))
    hs = layout.track_straight_m / 2
    r_in, r_out = layout.track_inner_radius_m, layout.track_outer_radius_m
    parts.append(line_strip("paint", np.array([[hs, -r_in], [hs, -r_out]]), 0.05, Z_LINES))
    for lane in range(layout.lane_count):
        y0 = -(r_in + lane * layout.lane_width_m)
        x = -hs + 3.0 + lane * 1.1
        parts.append(line_strip("paint", np.array([[x, y0], [x, y0 - layout.lane_width_m]]), 0.05, Z_LINES))
    # boxes: buildings, stands, goals, poles, fence, hedge, benches
    for b in layout.boxes:
        material = MATERIAL_KIND[b.kind]
        if b.name.startswith("fence_mesh"):
            material = "fence"
        elif b.name.endswith("_roof"):
            material = "metal"
        tile = spec[material][1]
        top = "concrete" if b.kind in ("building", "stand") and "roof" not in b.name else None
        ao_bottom = 0.6 if b.size[2] > 1.0 and b.kind in ("building", "stand", "hedge") else 0.85
        parts += box(material, b.center, b.size, b.yaw_rad, tile, ao_bottom, top_material=top)
    # trees and cones
    for t in layout.trees:
        parts.append(prism("bark", t.x, t.y, 0.0, t.trunk_height_m + 0.3, 0.16, 6, spec["bark"][1][0]))
        center = (t.x, t.y, t.trunk_height_m + t.crown_radius_m * 0.8)
        parts.append(icosphere_crown("foliage", center, t.crown_radius_m, rng, spec["foliage"][1][0]))
    for c in layout.cones:
        parts.append(prism("cone", c.x, c.y, 0.0, c.height_m, 0.13, 8, 0.5, top_radius=0.02))
    return parts


def _under_pitch_or_track(xy: np.ndarray, layout: PlaygroundLayout) -> np.ndarray:
    """Masks (3×N) of where the pitch, the track and the courtyard cover the grass (cells need not be drawn)."""
    pl, pw = layout.pitch_size_m
    pitch = (np.abs(xy[:, 0]) <= pl / 2) & (np.abs(xy[:, 1]) <= pw / 2)
    half = layout.track_straight_m / 2
    bend_x = np.clip(np.abs(xy[:, 0]), None, half)  # nearest point on the straight's centre segment
    radius = np.hypot(np.abs(xy[:, 0]) - bend_x, xy[:, 1])
    track = (radius >= layout.track_inner_radius_m) & (radius <= layout.track_outer_radius_m)
    court = (np.abs(xy[:, 0] + 15.0) <= 80.0) & (np.abs(xy[:, 1] - 82.5) <= 27.5)
    return np.stack([pitch, track, court])


def _courtyard(layout: PlaygroundLayout) -> MeshPart:
    """Asphalt between the track and the buildings, a 5 m grid so building shadows and AO bake in."""
    part = ground_grid("asphalt", (80.0, 27.5), 5.0, TEXTURE_SPECS["asphalt"][1][0], z=Z_ASPHALT)
    part.positions[:, 0] -= 15.0
    part.positions[:, 1] += 82.5
    part.uv = part.positions[:, :2] / TEXTURE_SPECS["asphalt"][1][0]
    return part


def build_playground(seed: int = 0, layout: PlaygroundLayout | None = None, lighting: Lighting | None = None,
                     tint: dict[str, tuple[float, float, float]] | None = None) -> Playground:
    """Build the playground for `seed`: merged meshes per material with baked lighting.

    `seed` also picks the textures; `layout` (default `generate_layout(seed)`) may come from another seed.
    `lighting`: sun and sky colours and weights for the bake (None = `Lighting()`). `tint`: per-material
    RGB multipliers (dimensionless, ≈ 1) applied to the baked colours — colour jitter without new textures.
    """
    layout = layout or generate_layout(seed)
    by_material: dict[str, list[MeshPart]] = {}
    for part in build_parts(layout):
        by_material.setdefault(part.material, []).append(part)
    parts = {name: merge_parts(group) for name, group in sorted(by_material.items())}
    colors = {}
    for name, part in parts.items():
        ao = part.ao if part.ao is not None else np.ones(len(part.positions))
        variation = None
        if name in ("grass", "asphalt", "track"):
            ao = ao * ground_occlusion(part.positions, layout)
            variation = _albedo_variation(part.positions, layout.seed)
        colors[name] = bake_vertex_colors(part.positions, part.normals, layout, ao, variation, lighting)
        if tint is not None and name in tint:
            colors[name] = np.clip(colors[name] * np.asarray(tint[name], float), 0.0, 1.0)
    playground = Playground(layout=layout, parts=parts, colors=colors, texture_seed=seed)
    if playground.triangle_count > TRIANGLE_BUDGET:
        raise SceneError(f"playground has {playground.triangle_count} triangles, over the {TRIANGLE_BUDGET} budget")
    log.info("playground seed %d: %d triangles in %d materials", seed, playground.triangle_count, len(parts))
    return playground


def to_trimesh_scene(playground: Playground):
    """A trimesh.Scene with one textured mesh per material; baked light as COLOR_0 vertex colours."""
    import trimesh
    from PIL import Image

    scene = trimesh.Scene()
    for name, part in playground.parts.items():
        material = trimesh.visual.material.PBRMaterial(
            name=name, baseColorTexture=Image.fromarray(playground.texture(name)), metallicFactor=0.0,
            roughnessFactor=0.9, doubleSided=True)
        visual = trimesh.visual.TextureVisuals(uv=part.uv, material=material)
        rgba = np.column_stack([playground.colors[name], np.ones(len(part.positions))])
        visual.vertex_attributes["color"] = (rgba * 255 + 0.5).astype(np.uint8)
        mesh = trimesh.Trimesh(part.positions, part.faces, vertex_normals=part.normals, visual=visual,
                               process=False)
        scene.add_geometry(mesh, node_name=name, geom_name=name)
    return scene


def export_glb(playground: Playground, path: str | Path) -> Path:
    """Write the playground as binary glTF (atomically: temp file, then rename)."""
    path = Path(path)
    if path.suffix.lower() != ".glb":
        raise SceneError(f"{path}: expected a .glb output path")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        data = to_trimesh_scene(playground).export(file_type="glb")
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_bytes(data)
        tmp.replace(path)
    except OSError as error:
        raise SceneError(f"{path}: cannot write glTF ({error.strerror})") from None
    return path


def mujoco_geoms_xml(layout: PlaygroundLayout, include_small: bool = False) -> str:
    """MJCF `<geom>` elements (for `<worldbody>`) of the layout's solid boxes: buildings, stands, goals,
    poles, hedge (and benches/fence when `include_small`). Ground contact is the vehicle's own plane."""
    lines = []
    for b in layout.boxes:
        if not include_small and b.kind in ("bench", "fence"):
            continue
        half = " ".join(f"{s / 2:.4f}" for s in b.size)
        pos = " ".join(f"{c:.4f}" for c in b.center)
        quat = f"{np.cos(b.yaw_rad / 2):.6f} 0 0 {np.sin(b.yaw_rad / 2):.6f}"
        lines.append(f'<geom name="{b.name}" type="box" pos="{pos}" size="{half}" quat="{quat}" '
                     f'group="1" rgba="0.6 0.6 0.6 1"/>')
    return "\n".join(lines)
