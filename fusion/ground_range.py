"""Height above the ground from the depth camera: a RANSAC ground plane per frame, a rangefinder for free.

The barometer drifts by metres over minutes, and the receiver's vertical is biased by as much, so a low
mission can fly the body into the ground (a ground strike). The RGB-D camera is pitched down and, at
mission heights, sees mostly ground: the dominant plane in its depth image whose normal points up (within
`max_tilt_deg` of the up direction the attitude estimate predicts) is the ground, and the body origin's
distance from it along its normal is the height above the ground, whatever the attitude.

Everything here is what the estimator side has: the frame's depth and written intrinsics, the written
camera mount (`T_body_camera`, camera → body, optical frame: x right, y down, z forward) and the attitude
estimate. The measurement's σ is PX4 EKF2's rangefinder default, 0.1 m plus 5 % of the range (its
`EKF2_RNG_NOISE` and `EKF2_RNG_SFE`), not a figure of our depth model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skytwin.core.frames import quat_wxyz_to_rotation
from skytwin.core.measurements import GroundRange, Intrinsics, RgbdFrame


@dataclass(frozen=True)
class GroundRangeOptions:
    """How the ground plane is found (depths in metres along the optical axis)."""

    period_s: float = 0.1  #: at most one range per this long [s] (the twin EKF's step)
    stride_px: int = 8  #: every stride-th pixel along both axes is a candidate point
    min_depth_m: float = 0.3
    max_depth_m: float = 10.0  #: a D435's useful range
    hypotheses: int = 64  #: RANSAC planes tried per frame
    inlier_m: float = 0.05  #: a point within this (plus `inlier_per_m2`·Z²) of the plane is an inlier ...
    inlier_per_m2: float = 0.015  #: ... a stereo camera's depth error grows as Z² (3σ of a D435's 2 % at 2 m)
    min_points: int = 300  #: fewer inliers: no measurement
    min_inlier_share: float = 0.5  #: of the valid candidate points
    max_tilt_deg: float = 15.0  #: the plane's normal off the predicted up direction
    sigma_m: float = 0.1  #: σ of a range: this plus `sigma_per_m` × the range (PX4 EKF2's defaults)
    sigma_per_m: float = 0.05


class GroundRanger:
    """One camera's ground plane per frame (`measure`), its rays cached for the frame's intrinsics."""

    def __init__(self, T_body_camera: np.ndarray, options: GroundRangeOptions | None = None, seed: int = 0) -> None:
        self.options = options or GroundRangeOptions()
        T = np.asarray(T_body_camera, float)
        self.R_body_camera = T[:3, :3]
        self.body_origin_camera = -T[:3, :3].T @ T[:3, 3]  #: the body origin in the optical frame [m]
        self._rng = np.random.default_rng([seed, 0x6E0D])
        self._intrinsics: Intrinsics | None = None
        self._rays: np.ndarray | None = None
        self._index: tuple[np.ndarray, np.ndarray] | None = None

    def _grid(self, intrinsics: Intrinsics) -> None:
        """The candidate pixels and their undistorted rays (x/z, y/z, 1), once per intrinsics."""
        from skytwin.core.camera_model import CameraModel

        s = self.options.stride_px
        v, u = np.mgrid[s // 2:intrinsics.height:s, s // 2:intrinsics.width:s]
        uv = np.stack([u.ravel(), v.ravel()], axis=1).astype(float)
        normalised = CameraModel(intrinsics).undistort(uv, K_pinhole=np.eye(3))
        self._rays = np.column_stack([normalised, np.ones(len(uv))])
        self._index = (v.ravel(), u.ravel())
        self._intrinsics = intrinsics

    def measure(self, frame: RgbdFrame, quat_wxyz: np.ndarray | None = None) -> GroundRange | None:
        """The body's height above the ground plane at the frame's time, or None (too few ground points, or
        no plane facing up). `quat_wxyz` is the body's attitude estimate (body FLU → ENU); without it the body
        is taken as level."""
        o = self.options
        points = self.points(frame)
        if len(points) < o.min_points:
            return None
        tolerance = o.inlier_m + o.inlier_per_m2 * points[:, 2] ** 2
        up = self._up_camera(quat_wxyz)
        plane = self._ransac(points, tolerance, up)
        if plane is None:
            return None
        normal, offset, inliers = self._refine(points, tolerance, *plane)
        if inliers.sum() < max(o.min_points, o.min_inlier_share * len(points)) or \
                np.degrees(np.arccos(np.clip(normal @ up, -1.0, 1.0))) > o.max_tilt_deg:
            return None
        height = float(normal @ self.body_origin_camera + offset)
        if height <= 0.0:
            return None
        return GroundRange(float(frame.t), height, o.sigma_m + o.sigma_per_m * height, int(inliers.sum()))

    def points(self, frame: RgbdFrame) -> np.ndarray:
        """The candidate pixels' points in the optical frame [m] (N×3), those with a depth in range only."""
        o = self.options
        if frame.intrinsics != self._intrinsics:
            self._grid(frame.intrinsics)
        z = frame.depth[self._index].astype(float) / float(frame.depth_scale)
        valid = (z >= o.min_depth_m) & (z <= o.max_depth_m)
        return self._rays[valid] * z[valid, None]

    def _up_camera(self, quat_wxyz: np.ndarray | None) -> np.ndarray:
        """ENU up in the optical frame, from the attitude estimate (level if none)."""
        up_body = np.array([0.0, 0.0, 1.0])
        if quat_wxyz is not None:
            up_body = quat_wxyz_to_rotation(quat_wxyz).inv().apply(up_body)
        return self.R_body_camera.T @ up_body

    def _ransac(self, points: np.ndarray, tolerance: np.ndarray, up: np.ndarray):
        """The plane (unit normal towards the camera, offset: n·X + d = 0 with d > 0) with most inliers among
        `hypotheses` random three-point planes facing up; None if none faces up."""
        o = self.options
        picks = self._rng.integers(0, len(points), size=(o.hypotheses, 3))
        a, b, c = points[picks[:, 0]], points[picks[:, 1]], points[picks[:, 2]]
        normals = np.cross(b - a, c - a)
        norms = np.linalg.norm(normals, axis=1)
        ok = norms > 1e-9
        normals[ok] /= norms[ok, None]
        normals *= np.where(normals @ up < 0.0, -1.0, 1.0)[:, None]  # facing the camera side, as up does
        ok &= normals @ up >= np.cos(np.radians(o.max_tilt_deg))
        if not ok.any():
            return None
        normals, a = normals[ok], a[ok]
        offsets = -np.einsum("ij,ij->i", normals, a)
        counts = (np.abs(points @ normals.T + offsets) <= tolerance[:, None]).sum(axis=0)
        best = int(np.argmax(counts))
        return normals[best], float(offsets[best])

    @staticmethod
    def _refine(points: np.ndarray, tolerance: np.ndarray, normal: np.ndarray, offset: float):
        """The plane through the hypothesis' inliers, fitted in inverse depth (twice: the second pass with the
        refined plane's inliers); (normal, offset, inlier mask). A plane n·X + d = 0 seen along rays r = X/Z is
        linear in 1/Z: r·w = 1/Z with w = −n/d. A stereo camera's error is constant in disparity, so this
        least squares weighs each point as its noise does: the far points, σZ ∝ Z², count little, and the
        bias of the range cut (far points whose noise took them past `max_depth_m` are missing) stays small."""
        inliers = np.abs(points @ normal + offset) <= tolerance
        for _ in range(2):
            if inliers.sum() < 3:
                break
            chosen = points[inliers]
            rays = chosen / chosen[:, 2:3]
            w = np.linalg.lstsq(rays, 1.0 / chosen[:, 2], rcond=None)[0]
            scale = float(np.linalg.norm(w))
            if scale == 0.0:
                break
            fitted, fitted_offset = -w / scale, 1.0 / scale
            if fitted @ normal < 0.0:
                break  # a plane behind the camera: keep the hypothesis'
            normal, offset = fitted, fitted_offset
            inliers = np.abs(points @ normal + offset) <= tolerance
        return normal, offset, inliers
