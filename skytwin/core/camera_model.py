"""The camera model: pinhole + Brown–Conrady (OpenCV's k1 k2 p1 p2 [k3]), on kornia's geometry.

One model serves every part that needs one: the renderer's distortion and rolling-shutter remap tables
(computed once per camera, applied per frame with `cv2.remap`), the VIO's keypoint undistortion and the
evaluation's reprojection checks. Pixel coordinates follow OpenCV (integer pixel centres, (u, v)); camera
points are in the optical frame (x right, y down, z forward) [m].

kornia runs on torch, so each call costs about a millisecond of overhead and full-frame work about 16 ms
(BENCHMARKS.md): use it for tables built once and for a few hundred keypoints, never per pixel per frame.
Everything is computed in float64 and returned as numpy.

    model = CameraModel(intrinsics)
    uv = model.project(points_cam)          # N×3 optical-frame points → N×2 distorted pixels
    xyz = model.unproject(uv, depth_m)      # and back, at z = depth
    pinhole_uv = model.undistort(uv)        # the ideal pinhole pixels (same K)
    pinhole_uv = model.undistort_keypoints(uv)   # the same through a table built once (per-keyframe use)
"""

from __future__ import annotations

import numpy as np

from skytwin.core.measurements import Intrinsics

#: fixed-point steps of the undistortion: 20 reach < 1e-6 px on a D435-class lens (kornia's default is 5)
UNDISTORT_ITERATIONS = 20


def _torch():
    import torch  # lazy: torch costs about a second to import, and most commands never need it

    return torch


class CameraModel:
    """Pinhole + Brown–Conrady camera of `intrinsics` ("none" = an ideal pinhole)."""

    def __init__(self, intrinsics: Intrinsics) -> None:
        self.intrinsics = intrinsics
        coefficients = list(intrinsics.distortion_coefficients) if intrinsics.distortion_model != "none" else []
        self.dist = np.array((coefficients + [0.0] * 5)[: max(5, len(coefficients))], float)
        self.K = intrinsics.K
        self._keypoint_table: np.ndarray | None = None

    @property
    def distorted(self) -> bool:
        return bool(np.any(self.dist != 0.0))

    def _t(self, array) -> object:
        return _torch().as_tensor(np.asarray(array, dtype=np.float64))

    # -- points ------------------------------------------------------------------------------------------
    def distort(self, uv_pinhole: np.ndarray, K_pinhole: np.ndarray | None = None) -> np.ndarray:
        """Ideal pinhole pixels (of `K_pinhole`, default this K) → distorted pixels (N×2)."""
        from kornia.geometry.calibration import distort_points

        uv = np.asarray(uv_pinhole, float).reshape(-1, 2)
        if not self.distorted and K_pinhole is None:
            return uv.copy()
        new_K = self._t(self.K if K_pinhole is None else K_pinhole)
        return distort_points(self._t(uv), self._t(self.K), self._t(self.dist), new_K).numpy()

    def undistort(self, uv: np.ndarray, K_pinhole: np.ndarray | None = None) -> np.ndarray:
        """Distorted pixels → ideal pinhole pixels of `K_pinhole` (default this K; the identity gives normalized
        image coordinates), N×2."""
        from kornia.geometry.calibration import undistort_points

        uv = np.asarray(uv, float).reshape(-1, 2)
        if not self.distorted and K_pinhole is None:
            return uv.copy()
        new_K = self._t(self.K if K_pinhole is None else K_pinhole)
        return undistort_points(self._t(uv), self._t(self.K), self._t(self.dist), new_K,
                                num_iters=UNDISTORT_ITERATIONS).numpy()

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """Optical-frame points (N×3, z > 0) → distorted pixels (N×2), as `cv2.projectPoints` with rvec = tvec = 0."""
        from kornia.geometry.camera import project_points

        pinhole = project_points(self._t(np.asarray(points_cam, float).reshape(-1, 3)), self._t(self.K)).numpy()
        return self.distort(pinhole)

    def unproject(self, uv: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        """Distorted pixels (N×2) and z-depths (N) [m] → optical-frame points (N×3)."""
        from kornia.geometry.camera import unproject_points

        pinhole = self.undistort(uv)
        depth = self._t(np.asarray(depth_m, float).reshape(-1, 1))
        return unproject_points(self._t(pinhole), depth, self._t(self.K)).numpy()

    # -- remap tables (built once per camera) -------------------------------------------------------------
    def pixel_grid(self) -> np.ndarray:
        """Every pixel centre (u, v) of the image, H×W×2 float64."""
        k = self.intrinsics
        v, u = np.mgrid[0:k.height, 0:k.width].astype(np.float64)
        return np.stack([u, v], axis=-1)

    def _table(self, fn, step: int) -> tuple[np.ndarray, np.ndarray]:
        """`fn` (N×2 pixels → N×2 pixels) over every pixel: exact on a grid every `step` px (edges included),
        bicubic splines in between (the lens maps are smooth: < 1e-4 px from the dense answer at step 8, for
        ~1/60 of kornia's cost)."""
        from scipy.interpolate import RectBivariateSpline

        k = self.intrinsics
        us = np.unique(np.r_[np.arange(0, k.width, step), k.width - 1]).astype(float)
        vs = np.unique(np.r_[np.arange(0, k.height, step), k.height - 1]).astype(float)
        grid = np.stack(np.meshgrid(us, vs), axis=-1).reshape(-1, 2)
        src = fn(grid).reshape(len(vs), len(us), 2)
        u_all, v_all = np.arange(k.width, dtype=float), np.arange(k.height, dtype=float)
        out = [RectBivariateSpline(vs, us, src[..., i], kx=3, ky=3)(v_all, u_all).astype(np.float32) for i in (0, 1)]
        return np.ascontiguousarray(out[0]), np.ascontiguousarray(out[1])

    def undistort_rectify_map(self, K_pinhole: np.ndarray | None = None, step: int = 8,
                              ) -> tuple[np.ndarray, np.ndarray]:
        """For each pixel of the ideal pinhole image (of `K_pinhole`), where to sample the distorted one: the
        tables of `cv2.initUndistortRectifyMap(K, dist, None, K_pinhole, size, CV_32FC1)`."""
        new_K = self.K if K_pinhole is None else K_pinhole
        return self._table(lambda uv: self.distort(uv, new_K), step)

    def distortion_map(self, K_pinhole: np.ndarray, step: int = 8) -> tuple[np.ndarray, np.ndarray]:
        """For each pixel of this (distorted) camera, where to sample a pinhole render of `K_pinhole`: the
        renderer's lens table (the inverse of `undistort_rectify_map`)."""
        return self._table(lambda uv: self.undistort(uv, K_pinhole), step)

    def undistort_keypoints(self, uv: np.ndarray) -> np.ndarray:
        """`undistort` for many calls of a few hundred points (the VIO's keyframes): a bilinear lookup in the
        kornia table `distortion_map(K)`, built on the first call (< 1e-3 px from `undistort` inside the
        image; points outside are clamped to its border)."""
        if self._keypoint_table is None:
            self._keypoint_table = np.stack(self.distortion_map(self.K), axis=-1).astype(np.float64)
        table = self._keypoint_table
        h, w = table.shape[:2]
        uv = np.asarray(uv, float).reshape(-1, 2)
        u, v = np.clip(uv[:, 0], 0, w - 1), np.clip(uv[:, 1], 0, h - 1)
        u0, v0 = np.minimum(u.astype(int), w - 2), np.minimum(v.astype(int), h - 2)
        a, b = (u - u0)[:, None], (v - v0)[:, None]
        return ((1 - a) * (1 - b) * table[v0, u0] + a * (1 - b) * table[v0, u0 + 1]
                + (1 - a) * b * table[v0 + 1, u0] + a * b * table[v0 + 1, u0 + 1])

    def readout_time_map(self, line_delay_s: float) -> np.ndarray:
        """Rolling shutter: each row's readout time [s] relative to the middle row (H×1 float32); the
        per-frame shift is the image motion times this, applied with `cv2.remap`."""
        h = self.intrinsics.height
        return ((np.arange(h, dtype=np.float32) - h / 2.0) * np.float32(line_delay_s))[:, None]

    def reprojection_error_px(self, other: CameraModel, points_cam: np.ndarray,
                              T_other_this: np.ndarray | None = None) -> np.ndarray:
        """Per-point pixel distance between this camera's and `other`'s projections of the same points (given
        in this camera's frame; `T_other_this` maps them into `other`'s, identity by default)."""
        points = np.asarray(points_cam, float).reshape(-1, 3)
        moved = points if T_other_this is None else points @ T_other_this[:3, :3].T + T_other_this[:3, 3]
        return np.linalg.norm(self.project(points) - other.project(moved), axis=1)
