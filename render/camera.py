"""`RgbdCamera`: a RealSense-D435-like RGB-D camera over the meshed playground.

Rendering is pyrender FLAT (unlit: texture × baked light) off-screen on OSMesa (or EGL), read back
with our own fast linearisation, then the colour effects (render/effects.py) and the stereo depth
model (render/depth_noise.py) run as image processing.

    camera = RgbdCamera()                     # D435 colour intrinsics, default effects
    frame, truth = camera.render(T_world_camera, t=0.05)
    frame.rgb.shape, frame.depth.dtype        # (480, 640, 3), uint16 (1000 per metre)
    future = camera.render_async(T_world_camera, t=0.10)   # GL now, effects on the other core
    frame, truth = future.result()

`RgbdFrame` is what a real camera gives; `RenderTruth` (noise-free float depth, clean colour) is
for evaluation only — estimators never receive it.
"""

from __future__ import annotations

import logging
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import cv2
import numpy as np

from skytwin.core.checks import check_finite, check_pose
from skytwin.core.errors import RenderError
from skytwin.core.measurements import D435_COLOR_640x480, Intrinsics, RgbdFrame
from skytwin.render.depth_noise import DepthNoiseParams, DepthSensor
from skytwin.render.effects import CameraMotion, ColorPipeline, EffectParams, validate_effects
from skytwin.render.gl_scene import SKY_DISTANCE_M, ZFAR_M, ZNEAR_M

log = logging.getLogger(__name__)

#: optical (x right, y down, z forward) → OpenGL camera (x right, y up, z backward)
_OPTICAL_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])

__all__ = ["CameraMotion", "CameraSpec", "RenderTruth", "RgbdCamera"]


@dataclass(frozen=True)
class RenderTruth:
    """Evaluation-only truth of one render: clean colour, noise-free z-depth [m] (0 = sky), pose."""

    t: float
    depth_m: np.ndarray
    rgb_clean: np.ndarray
    T_world_camera: np.ndarray
    exposure_s: float
    gain: float
    blur_px: float


@dataclass(frozen=True)
class CameraSpec:
    """What a camera built with these arguments delivers, known before any GL or image processing: its
    effects, their constants, its intrinsics (with lens distortion, carrying the coefficients) and depth
    units per metre."""

    intrinsics: Intrinsics
    effects: tuple[str, ...]
    effect_params: EffectParams
    depth_scale: float

    @classmethod
    def of(cls, intrinsics: Intrinsics, effects="default", effect_params: EffectParams | None = None,
           depth_params: DepthNoiseParams | None = None) -> CameraSpec:
        if not isinstance(intrinsics, Intrinsics):
            raise RenderError(f"intrinsics: expected skytwin Intrinsics, got {type(intrinsics).__name__}")
        effects = validate_effects(effects)
        effect_params = effect_params or EffectParams()
        if "distortion" in effects:
            intrinsics = Intrinsics(intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy, intrinsics.width,
                                    intrinsics.height, "radtan", tuple(effect_params.distortion_coefficients))
        return cls(intrinsics, effects, effect_params, (depth_params or DepthNoiseParams()).depth_scale)


class RgbdCamera:
    """Off-screen RGB-D camera. One GL context per camera; not thread-safe (GL is single-threaded).

    `effects`: "default", "all", "none" or a list of effect names (render/effects.py);
    `depth_noise`: the stereo depth model on or off. Everything random is seeded from `seed`.
    """

    def __init__(self, intrinsics: Intrinsics = D435_COLOR_640x480, effects="default", seed: int = 0,
                 playground=None, effect_params: EffectParams | None = None,
                 depth_params: DepthNoiseParams | None = None, depth_noise: bool = True) -> None:
        spec = CameraSpec.of(intrinsics, effects, effect_params, depth_params)
        self.effects, self.effect_params, self.intrinsics = spec.effects, spec.effect_params, spec.intrinsics
        self.seed = seed
        if playground is None:
            from skytwin.scene.playground import build_playground

            playground = build_playground(0)
        self.playground = playground
        self._render_intrinsics, self._distortion_maps = self._plan_distortion()
        self._colors = ColorPipeline(self._render_intrinsics, self.effects, seed, self.effect_params)
        self._depth = DepthSensor(self.intrinsics.width, self.intrinsics.height, self.intrinsics.fx, seed,
                                  depth_params, enabled=depth_noise)
        self.depth_scale = spec.depth_scale
        self._gl = None
        # one worker keeps effect state (auto-exposure, RNG) in submission order: deterministic
        self._post = ThreadPoolExecutor(max_workers=1, thread_name_prefix="rgbd-effects")
        self._depth_worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="rgbd-depth")

    # -- GL ------------------------------------------------------------------------------------------------
    def _ensure_gl(self) -> None:
        if self._gl is not None:
            return
        from skytwin.render.gl_context import create_offscreen_renderer

        renderer = create_offscreen_renderer(self._render_intrinsics.width, self._render_intrinsics.height)
        import pyrender

        from skytwin.render.gl_scene import build_pyrender_scene, fix_draw_order

        k = self._render_intrinsics
        scene = build_pyrender_scene(self.playground)
        fix_draw_order(renderer, scene)
        # OpenCV puts pixel centres at integer coordinates, OpenGL at +0.5: shift the principal point so the
        # render follows OpenCV's convention (the one ORB, the VIO and every dataset tool assume)
        camera = pyrender.IntrinsicsCamera(k.fx, k.fy, k.cx + 0.5, k.cy + 0.5, znear=ZNEAR_M, zfar=ZFAR_M)
        node = scene.add(camera, pose=np.eye(4))
        self._gl = (renderer, scene, node, pyrender.RenderFlags.FLAT)
        self._fast_read = not renderer._platform.supports_framebuffers()
        self._depth_raw = np.empty((k.height, k.width), np.float32)
        self._color_raw = np.empty((k.height, k.width, 3), np.uint8)

    def close(self) -> None:
        self._post.shutdown(wait=True)
        self._depth_worker.shutdown(wait=True)
        if self._gl is not None:
            self._gl[0].delete()
            self._gl = None

    def __enter__(self) -> RgbdCamera:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def render_raw(self, T_world_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clean FLAT render at the render intrinsics: (rgb uint8 H×W×3, z-depth float32 [m], 0 = sky)."""
        check_pose(np.asarray(T_world_camera, float), "T_world_camera", tol=1e-5)
        self._ensure_gl()
        renderer, scene, node, flags = self._gl
        scene.set_pose(node, np.asarray(T_world_camera, float) @ _OPTICAL_TO_GL)
        if self._fast_read:
            renderer._platform.make_current()
            renderer._renderer.render(scene, flags)
            color, depth = self._read_front_buffer()
        else:
            color, depth = renderer.render(scene, flags)
            depth = np.where(depth > SKY_DISTANCE_M, 0, depth).astype(np.float32)
        if not color[::16, ::16].any():
            raise RenderError("GL returned an all-black frame (broken context or driver); refusing to return it")
        return color, depth

    def _read_front_buffer(self) -> tuple[np.ndarray, np.ndarray]:
        """glReadPixels straight into preallocated arrays, linearised in place (pyrender's own readback
        allocates and masks several full-frame arrays per call)."""
        from OpenGL import GL

        k = self._render_intrinsics
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, 0)
        GL.glReadBuffer(GL.GL_FRONT)
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        GL.glReadPixels(0, 0, k.width, k.height, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT, self._depth_raw)
        GL.glReadPixels(0, 0, k.width, k.height, GL.GL_RGB, GL.GL_UNSIGNED_BYTE, self._color_raw)
        n, f = ZNEAR_M, ZFAR_M
        ndc = self._depth_raw[::-1]  # GL rows are bottom-up
        depth = np.float32(2.0 * n * f) / (np.float32(f + n) - (ndc * np.float32(2.0) - np.float32(1.0))
                                           * np.float32(f - n))
        depth[depth > SKY_DISTANCE_M] = 0.0
        return self._color_raw[::-1].copy(), depth

    # -- distortion -------------------------------------------------------------------------------------
    def _plan_distortion(self):
        """With lens distortion, render a slightly wider pinhole view and remap it into the distorted image.

        The table comes from the camera model (`skytwin.core.camera_model`, kornia), once per camera; each
        frame only runs `cv2.remap`."""
        k = self.intrinsics
        if k.distortion_model == "none":
            return k, None
        from skytwin.core.camera_model import CameraModel

        # each distorted pixel's ray as normalized pinhole coordinates (x/z, y/z)
        nx, ny = CameraModel(k).distortion_map(np.eye(3))
        # choose a wider render so every distorted pixel's source ray lies inside it
        need_x = max(np.abs(nx.min()) * k.fx / k.cx, nx.max() * k.fx / (k.width - k.cx))
        need_y = max(np.abs(ny.min()) * k.fy / k.cy, ny.max() * k.fy / (k.height - k.cy))
        shrink = float(max(need_x, need_y, 1.0)) * 1.01
        render = Intrinsics(k.fx / shrink, k.fy / shrink, k.cx, k.cy, k.width, k.height)
        map_x = (nx * np.float32(render.fx) + np.float32(render.cx)).astype(np.float32)
        map_y = (ny * np.float32(render.fy) + np.float32(render.cy)).astype(np.float32)
        return render, (map_x, map_y)

    # -- the camera -----------------------------------------------------------------------------------------
    def render(self, T_world_camera: np.ndarray, t: float, motion: CameraMotion | None = None,
               ) -> tuple[RgbdFrame, RenderTruth]:
        """One RGB-D frame at time `t` [s] from the optical-frame pose `T_world_camera` (world ENU).

        `motion` (optical-frame velocities during the exposure) drives motion blur and rolling shutter.
        """
        return self.render_async(T_world_camera, t, motion).result()

    def render_async(self, T_world_camera: np.ndarray, t: float, motion: CameraMotion | None = None,
                     ) -> Future:
        """Render the GL frame now (in the calling thread, which owns the GL context) and run the colour
        effects and depth model on a worker thread; returns a Future of (RgbdFrame, RenderTruth).

        OpenCV and numpy release the GIL, so the next GL frame (or the physics) overlaps with this frame's
        image processing on the second core. Results are identical to `render`, in submission order.
        """
        check_finite(t, "render time t")
        if motion is not None:
            check_finite(np.asarray(motion.linear_velocity, float), "motion.linear_velocity")
            check_finite(np.asarray(motion.angular_velocity, float), "motion.angular_velocity")
        clean_rgb, depth_m = self.render_raw(T_world_camera)
        pose = np.array(T_world_camera, float)
        return self._post.submit(self._finish, clean_rgb, depth_m, pose, float(t), motion)

    def _finish(self, clean_rgb: np.ndarray, depth_m: np.ndarray, T_world_camera: np.ndarray, t: float,
                motion: CameraMotion | None) -> tuple[RgbdFrame, RenderTruth]:
        if self._distortion_maps is not None:
            map_x, map_y = self._distortion_maps
            clean_rgb = cv2.remap(clean_rgb, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            depth_m = cv2.remap(depth_m, map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)
        # the depth model's draws on a second worker while the colour effects run here (OpenCV and numpy
        # release the GIL); each keeps its own seeded generators, so the numbers do not depend on the overlap
        depth_part = self._depth_worker.submit(self._depth.measure_before_color, depth_m)
        rgb, exposure = self._colors.apply(clean_rgb, depth_m, t, motion)
        depth = depth_part.result()(rgb)
        frame = RgbdFrame(t=t, rgb=rgb, depth=depth, intrinsics=self.intrinsics, depth_scale=self.depth_scale)
        truth = RenderTruth(t, depth_m, clean_rgb, T_world_camera, exposure.exposure_s, exposure.gain,
                            exposure.blur_px)
        return frame, truth
