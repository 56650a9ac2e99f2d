"""Render benchmark: our RGB-D camera against stock pyrender and MuJoCo's renderer, side by side.

All variants render the same playground along the same flight path at 640×480 (colour + depth) in one
run, on the same GL backend. One line per variant with its fps and ms/frame, then the ratios the targets
name. Reproduce with:  .venv/bin/python benchmarks/render.py [--frames N]

(a) ours, the dataset's default effects (`sensor_realism: on`: the renderer's default set plus a 25-ms
    rolling shutter and the Brown–Conrady lens, and the depth's block-matching artefacts), pipelined
    (`render_async`: GL frame k+1 while effects of frame k run)
(a0) ours, the renderer's default set only (the older datasets), pipelined
(a1) the same, synchronous `render` (one frame's latency)
(b) ours, all effects (pipelined)   (c) ours, raw RGB-D (no effects, no depth noise)
(d) stock pyrender, default lit shading (PBR, one directional light), on the exported .glb
(e) stock pyrender + only our shader-cache fix, lit, same .glb
(f) MuJoCo's own renderer (textured meshes, headlight) on the same geometry

Then the camera model's split (`--camera-model-only` prints just this): what kornia computes once per camera
or on a few hundred keypoints, against OpenCV, and the per-frame `cv2.remap` that applies its tables.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from skytwin.core.gl import select_gl_backend  # noqa: E402  (must run before any GL import)

BACKEND = select_gl_backend()

import cv2  # noqa: E402

from skytwin.core.frames import camera_mount_T_body_camera  # noqa: E402
from skytwin.core.measurements import D435_COLOR_640x480 as K  # noqa: E402
from skytwin.flight.demo import demo_flight_path  # noqa: E402
from skytwin.render import CameraMotion, RgbdCamera  # noqa: E402
from skytwin.scene.playground import build_playground, export_glb  # noqa: E402

OPTICAL_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])


def time_frames(render_one, poses, warmup: int = 3) -> tuple[float, float]:
    """(median wall seconds, mean process-CPU seconds) per frame over `poses`, after `warmup` frames."""
    for T in poses[:warmup]:
        render_one(T, 0)
    times = []
    cpu_start = time.process_time()
    for k, T in enumerate(poses):
        start = time.perf_counter()
        render_one(T, k)
        times.append(time.perf_counter() - start)
    return float(np.median(times)), (time.process_time() - cpu_start) / len(poses)


def time_pipelined(camera, poses, motion, warmup: int = 3) -> tuple[float, float]:
    """(wall seconds, CPU seconds) per frame when frames are submitted with render_async and collected one
    frame behind, as the dataset generator does."""
    for T in poses[:warmup]:
        camera.render(T, 0.0, motion)
    start, cpu_start = time.perf_counter(), time.process_time()
    pending = None
    for k, T in enumerate(poses):
        future = camera.render_async(T, t=k / 20.0, motion=motion)
        if pending is not None:
            pending.result()
        pending = future
    pending.result()
    return (time.perf_counter() - start) / len(poses), (time.process_time() - cpu_start) / len(poses)


MOTION = CameraMotion(np.array([0.0, 0.0, 5.0]), np.array([0.05, 0.1, 0.0]))  # 5 m/s forward, slight turn


def ours(playground, effects, depth_noise=True):
    camera = RgbdCamera(effects=effects, seed=0, playground=playground, depth_noise=depth_noise)
    return lambda T, k: camera.render(T, t=k / 20.0, motion=MOTION)


def stock_pyrender(glb: Path, fix_cache: bool):
    import pyrender
    import trimesh

    from skytwin.render.gl_context import create_offscreen_renderer

    scene = pyrender.Scene.from_trimesh_scene(trimesh.load(glb), bg_color=[0.86, 0.9, 0.95, 1.0])
    scene.add(pyrender.DirectionalLight(color=np.ones(3), intensity=3.0),
              pose=np.array([[1, 0, 0, 0], [0, 0.6, -0.8, 0], [0, 0.8, 0.6, 0], [0, 0, 0, 1.0]]))
    node = scene.add(pyrender.IntrinsicsCamera(K.fx, K.fy, K.cx + 0.5, K.cy + 0.5, znear=0.1, zfar=4000.0))
    renderer = create_offscreen_renderer(K.width, K.height, fix_shader_cache=fix_cache)

    def render(T, k):
        scene.set_pose(node, T @ OPTICAL_TO_GL)
        return renderer.render(scene)  # default flags: lit PBR shading

    return render, renderer


def mujoco_renderer(playground, workdir: Path):
    """The same meshes and textures as an MJCF model, drawn by mujoco.Renderer (its own GL path)."""
    import mujoco

    assets, bodies = [], []
    for name, part in playground.parts.items():
        png = workdir / f"{name}.png"
        cv2.imwrite(str(png), cv2.cvtColor(playground.texture(name), cv2.COLOR_RGB2BGR))
        vertices = " ".join(f"{v:.4f}" for v in part.positions.ravel())
        faces = " ".join(str(int(i)) for i in part.faces.ravel())
        uv = " ".join(f"{v:.4f}" for v in part.uv.ravel())
        assets.append(f'<texture name="t_{name}" type="2d" file="{png}"/>'
                      f'<material name="m_{name}" texture="t_{name}" texuniform="false" texrepeat="1 1"/>'
                      f'<mesh name="{name}" vertex="{vertices}" face="{faces}" texcoord="{uv}" inertia="shell"/>')
        bodies.append(f'<geom type="mesh" mesh="{name}" material="m_{name}" contype="0" conaffinity="0"/>')
    fovy = np.degrees(2 * np.arctan(K.height / 2 / K.fy))
    xml = f"""<mujoco><visual><global offwidth="{K.width}" offheight="{K.height}"/>
      <map znear="0.0001" zfar="4000"/></visual>
      <asset>{''.join(assets)}</asset>
      <worldbody><light directional="true" dir="0 -0.6 -0.8"/>{''.join(bodies)}
      <camera name="cam" pos="0 0 5" fovy="{fovy:.4f}"/></worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, K.height, K.width)

    def render(T, k):
        from scipy.spatial.transform import Rotation

        R_gl = (T @ OPTICAL_TO_GL)[:3, :3]
        x, y, z, w = Rotation.from_matrix(R_gl).as_quat()
        model.cam_pos[0] = T[:3, 3]
        model.cam_quat[0] = [w, x, y, z]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        renderer.disable_depth_rendering()
        renderer.update_scene(data, camera="cam")
        rgb = renderer.render()
        renderer.enable_depth_rendering()
        renderer.update_scene(data, camera="cam")
        depth = renderer.render()
        return rgb, depth

    return render, renderer


def _best_of(fn, repeats: int = 5) -> float:
    """The fastest of `repeats` calls [s] (the least disturbed by a shared machine)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def camera_model_split() -> None:
    """kornia (once per camera, per keyframe) against OpenCV, and the per-frame remap, in ms."""
    import torch
    from kornia.geometry.calibration import undistort_image, undistort_points

    from skytwin.core.camera_model import CameraModel
    from skytwin.core.measurements import Intrinsics
    from skytwin.render.effects import EffectParams

    k = Intrinsics(K.fx, K.fy, K.cx, K.cy, K.width, K.height, "radtan", EffectParams().distortion_coefficients)
    model = CameraModel(k)
    model.undistort(np.zeros((1, 2)))  # torch's first-call set-up, not counted
    rng = np.random.default_rng(0)
    keypoints = rng.uniform([0, 0], [k.width, k.height], (300, 2))
    image = rng.integers(0, 255, (k.height, k.width, 3), dtype=np.uint8)
    map_x, map_y = model.distortion_map(k.K)
    grid = torch.as_tensor(model.pixel_grid().reshape(-1, 2))
    Kt, dt = torch.as_tensor(k.K), torch.as_tensor(model.dist)
    image_t = torch.as_tensor(image).permute(2, 0, 1)[None].float()
    rows = [
        ("once per camera", "lens table, kornia on an 8-px grid + splines", lambda: model.distortion_map(k.K)),
        ("once per camera", "undistort table, kornia (8-px grid + splines)", lambda: model.undistort_rectify_map()),
        ("once per camera", "cv2.initUndistortRectifyMap", lambda: cv2.initUndistortRectifyMap(
            k.K, model.dist, None, k.K, (k.width, k.height), cv2.CV_32FC1)),
        ("(not used)", "kornia undistort_points, every pixel, 5 steps", lambda: undistort_points(grid, Kt, dt)),
        ("per frame", "cv2.remap RGB with the lens table", lambda: cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR)),
        ("(not used)", "kornia undistort_image RGB", lambda: undistort_image(image_t, Kt[None].float(),
                                                                           dt[None].float())),
        ("(not used)", "kornia undistort, 300 keypoints", lambda: model.undistort(keypoints)),
        ("per keyframe", "kornia table lookup, 300 keypoints", lambda: model.undistort_keypoints(keypoints)),
        ("per keyframe", "cv2.undistortPoints, 300 keypoints", lambda: cv2.undistortPoints(
            keypoints.reshape(-1, 1, 2), k.K, model.dist, P=k.K)),
    ]
    print(f"camera model split (torch {torch.__version__}, {torch.get_num_threads()} threads), best of 5:")
    for when, label, fn in rows:
        print(f"  {when:16s} {label:48s} {1000 * _best_of(fn):8.2f} ms", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=60, help="frames per fast variant (default 60)")
    parser.add_argument("--slow-frames", type=int, default=12, help="frames for the stock lit variant (d)")
    parser.add_argument("--save", help="write one frame of each variant as PNG into this folder")
    parser.add_argument("--camera-model-only", action="store_true", help="print only the camera model's split")
    args = parser.parse_args()
    if args.camera_model_only:
        camera_model_split()
        return
    playground = build_playground(0)
    T_body_camera = camera_mount_T_body_camera(45.0)
    bodies, _ = demo_flight_path(playground.layout, max(args.frames, 200))
    step = max(1, len(bodies) // args.frames)
    poses = [T @ T_body_camera for T in bodies[::step][: args.frames]]
    slow_poses = poses[:: max(1, len(poses) // args.slow_frames)][: args.slow_frames]
    print(f"machine: {os.cpu_count()} cores; GL backend {BACKEND}; 640x480 colour + depth; "
          f"{playground.triangle_count} triangles; {len(poses)} poses along the demo path")
    results: dict[str, float] = {}
    from skytwin.flight.rig import REALISM_EFFECTS, ROLLING_SHUTTER_READOUT_S
    from skytwin.render.depth_noise import REALISTIC_DEPTH
    from skytwin.render.effects import DEFAULT_EFFECTS, EffectParams

    realism = EffectParams(line_readout_s=ROLLING_SHUTTER_READOUT_S / K.height)
    for key, label, effects, params, depth in (
            ("a", "ours, dataset defaults, pipelined", [*DEFAULT_EFFECTS, *REALISM_EFFECTS], realism, REALISTIC_DEPTH),
            ("a0", "ours, renderer defaults, pipelined", "default", None, None),
            ("b", "ours, all effects, pipelined", "all", realism, REALISTIC_DEPTH)):
        with RgbdCamera(effects=effects, seed=0, playground=playground, effect_params=params,
                        depth_params=depth) as camera:
            wall, cpu = time_pipelined(camera, poses, MOTION)
        results[key] = wall
        print(f"({key}) {label:34s} {1 / wall:7.1f} fps  {1000 * wall:7.1f} ms/frame  "
              f"CPU {1000 * cpu:6.1f} ms/frame  [{len(poses)} frames]", flush=True)
    variants = [
        ("a1", "ours, default effects, synchronous", lambda: ours(playground, "default"), poses),
        ("c", "ours, raw RGB-D", lambda: ours(playground, "none", depth_noise=False), poses),
    ]
    with tempfile.TemporaryDirectory() as tmp:
        glb = export_glb(playground, Path(tmp) / "playground.glb")
        variants += [
            ("d", "stock pyrender, lit, .glb", lambda: stock_pyrender(glb, fix_cache=False)[0], slow_poses),
            ("e", "stock pyrender + cache fix, lit", lambda: stock_pyrender(glb, fix_cache=True)[0], poses),
            ("f", "MuJoCo renderer, same meshes", lambda: mujoco_renderer(playground, Path(tmp))[0], poses),
        ]
        for key, label, make, variant_poses in variants:
            render_one = make()
            seconds, cpu = time_frames(render_one, variant_poses)
            results[key] = seconds
            print(f"({key}) {label:34s} {1 / seconds:7.1f} fps  {1000 * seconds:7.1f} ms/frame  "
                  f"CPU {1000 * cpu:6.1f} ms/frame  [{len(variant_poses)} frames]", flush=True)
            if args.save:
                out = render_one(variant_poses[len(variant_poses) // 2], 0)
                rgb = out[0].rgb if hasattr(out[0], "rgb") else out[0]
                Path(args.save).mkdir(parents=True, exist_ok=True)
                cv2.imwrite(str(Path(args.save) / f"{key}.png"), cv2.cvtColor(np.asarray(rgb), cv2.COLOR_RGB2BGR))
    a = results["a"]
    print(f"targets: (a) >= 40 fps: {1 / a:.1f} fps -> {'met' if 1 / a >= 40 else 'NOT met'}; "
          f"(a)/(d) = {results['d'] / a:.1f}x (target >= 10x) -> {'met' if results['d'] / a >= 10 else 'NOT met'}; "
          f"(a)/(f) = {results['f'] / a:.1f}x (target >= 3x) -> {'met' if results['f'] / a >= 3 else 'NOT met'}; "
          f"(a)/(e) = {results['e'] / a:.1f}x (our design beyond the cache fix)")
    camera_model_split()


if __name__ == "__main__":
    main()
