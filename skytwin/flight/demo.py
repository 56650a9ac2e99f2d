"""The render demo: fly the camera along a lap of the running track and write frames + a contact sheet.

It needs nothing but the scene and the camera, so it shows the sensor twin on a fresh machine in about a
minute. The camera rides on a body following the track's lane 4 at 3–8 m, pitched down 45° (the default
mount), then climbs to 30 m; poses come from a smooth closed-form path, not from the flight simulator.
"""

from __future__ import annotations

import logging
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from skytwin.core.errors import SkytwinError
from skytwin.core.frames import camera_mount_T_body_camera, make_transform
from skytwin.render import CameraMotion, RgbdCamera
from skytwin.scene.layout import track_centerline
from skytwin.scene.playground import build_playground

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DemoResult:
    out_dir: Path
    frames: int
    contact_sheet: Path
    seconds: float


def demo_flight_path(layout, n_frames: int, rate_hz: float = 20.0):
    """Body poses (T_world_body) and velocities along lane 4, altitude 3→8 m and back, then a climb to 30 m."""
    lap = track_centerline(layout, lane=4, n_points=2000)
    poses, velocities = [], []
    speed = 5.0  # m/s along the track
    seg = np.linalg.norm(np.diff(np.vstack([lap, lap[:1]]), axis=0), axis=1)
    s_of_point = np.concatenate([[0], np.cumsum(seg)])
    for k in range(n_frames):
        t = k / rate_hz
        s = (speed * t) % s_of_point[-1]
        i = int(np.searchsorted(s_of_point, s, side="right") - 1) % len(lap)
        p = lap[i]
        heading = lap[(i + 1) % len(lap)] - lap[i - 1]
        yaw = np.arctan2(heading[1], heading[0])
        climb = k / max(n_frames - 1, 1)
        # 3 m → 8 m and back over the first 70 %, then a climb to 30 m (where depth is mostly invalid)
        altitude = 5.5 - 2.5 * np.cos(2 * np.pi * climb / 0.7) if climb < 0.7 else 3.0 + (climb - 0.7) / 0.3 * 27.0
        T = make_transform(Rotation.from_euler("z", yaw).as_matrix(), [p[0], p[1], altitude])
        poses.append(T)
        velocities.append(np.array([speed * np.cos(yaw), speed * np.sin(yaw), 0.0]))
    return poses, velocities


def run_demo(out_dir: str | Path, frames: int = 60, seed: int = 0, force: bool = False) -> DemoResult:
    """Render `frames` frames along the demo path into `out_dir` (PNG colour, 16-bit depth, contact sheet)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and any(out_dir.iterdir()) and not force:
        raise SkytwinError(f"{out_dir} exists and is not empty; pass --force to replace it")
    tmp = out_dir.with_name(f".{out_dir.name}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "rgb").mkdir(parents=True)
    (tmp / "depth").mkdir()
    start = time.perf_counter()
    playground = build_playground(seed)
    T_body_camera = camera_mount_T_body_camera(45.0)
    poses, velocities = demo_flight_path(playground.layout, frames)
    picks = sorted(set(np.linspace(0, frames - 1, 5).astype(int)))
    sheet_frames, captions = [], []
    with RgbdCamera(seed=seed, playground=playground) as camera:
        for k, (T_world_body, v_world) in enumerate(tqdm(list(zip(poses, velocities, strict=True)),
                                                         desc="render", unit="frame")):
            T_world_camera = T_world_body @ T_body_camera
            R_wc = T_world_camera[:3, :3]
            motion = CameraMotion(R_wc.T @ v_world, np.zeros(3))
            frame, _ = camera.render(T_world_camera, t=k / 20.0, motion=motion)
            cv2.imwrite(str(tmp / "rgb" / f"{k:05d}.png"), cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR))
            cv2.imwrite(str(tmp / "depth" / f"{k:05d}.png"), frame.depth)
            if k in picks:
                sheet_frames.append(frame)
                captions.append(f"t={frame.t:.2f}s  alt {T_world_body[2, 3]:.1f} m")
    from skytwin.eval.contact_sheet import contact_sheet

    sheet = contact_sheet(sheet_frames, captions)
    cv2.imwrite(str(tmp / "contact_sheet.png"), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    if out_dir.exists():
        shutil.rmtree(out_dir)
    os.replace(tmp, out_dir)
    seconds = time.perf_counter() - start
    log.info("demo: %d frames in %.1f s → %s", frames, seconds, out_dir)
    return DemoResult(out_dir, frames, out_dir / "contact_sheet.png", seconds)
