"""A VIO trajectory as the pose graph consumes it: TUM body poses + the `.cov.csv` beside them.

The VIO's world frame is gravity-aligned (z up) but its yaw and origin are arbitrary (not ENU).
Covariances are the contracts' world-frame (x y z roll pitch yaw) 6×6; NaN when unknown (then the
pose graph falls back to the paper's 0.1). Interpolation between poses: linear in the se(3) tangent
of the relative motion (gtsam Pose3 Exp/Log).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import gtsam
import numpy as np

from skytwin.core.errors import DatasetError, FusionError
from skytwin.core.measurements import PoseEstimate
from skytwin.io.trajectory import read_estimate_track


def pose3(position: np.ndarray, quat_wxyz: np.ndarray) -> gtsam.Pose3:
    w, x, y, z = (float(v) for v in quat_wxyz)
    return gtsam.Pose3(gtsam.Rot3.Quaternion(w, x, y, z), np.asarray(position, dtype=float))


@dataclass
class VioTrack:
    """N VIO keyframe poses: t [s] (strictly increasing), poses (gtsam.Pose3, VIO world ← body), cov (N×6×6).

    Online, the track grows with `append` as the VIO delivers keyframes (`VioTrack.empty()` to start)."""

    t: np.ndarray
    poses: list[gtsam.Pose3]
    cov: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    @classmethod
    def empty(cls) -> VioTrack:
        return cls(np.zeros(0), [], np.zeros((0, 6, 6)))

    def append(self, estimate: PoseEstimate) -> None:
        """Add the VIO's next keyframe estimate (its time must be later than the last one's)."""
        t = float(estimate.t)
        if len(self.t) and not t > self.t[-1]:
            raise FusionError(f"VIO keyframe at t={t:.9f} s is not after the previous one (t={self.t[-1]:.9f} s)")
        if not (np.isfinite(estimate.position_world).all() and np.isfinite(estimate.quat_wxyz).all()):
            where = np.asarray(estimate.position_world).tolist()
            raise FusionError(f"VIO keyframe at t={t:.3f} s is not finite: {where}")
        cov = np.full((6, 6), np.nan) if estimate.covariance is None else np.asarray(estimate.covariance, dtype=float)
        self.t = np.append(self.t, t)
        self.poses.append(pose3(estimate.position_world, estimate.quat_wxyz))
        self.cov = np.concatenate([self.cov, cov.reshape(1, 6, 6)])

    @classmethod
    def from_estimates(cls, estimates: list[PoseEstimate]) -> VioTrack:
        t = np.array([e.t for e in estimates], dtype=float)
        poses = [pose3(e.position_world, e.quat_wxyz) for e in estimates]
        cov = np.array([np.asarray(e.covariance, dtype=float) for e in estimates]).reshape(-1, 6, 6)
        return cls._checked(t, poses, cov, "VIO estimates")

    @classmethod
    def read(cls, path: str | Path) -> VioTrack:
        """Read a TUM file and, if present, its `.cov.csv` (rows matched by timestamp, else NaN)."""
        path = Path(path)
        try:
            track = read_estimate_track(path)
        except DatasetError as error:
            raise FusionError(f"--vio {path}: {error}") from None
        traj = track.trajectory
        poses = [pose3(p, q) for p, q in zip(traj.position_world, traj.quat_wxyz, strict=True)]
        cov = track.covariance
        return cls._checked(traj.t, poses, cov, str(path))

    @classmethod
    def _checked(cls, t: np.ndarray, poses: list[gtsam.Pose3], cov: np.ndarray, source: str) -> VioTrack:
        if len(t) < 2:
            raise FusionError(f"{source}: a VIO trajectory needs at least 2 poses, got {len(t)}")
        keep = np.concatenate([[True], np.diff(t) > 0])
        if not keep.all():
            if not (np.diff(t) >= 0).all():
                raise FusionError(f"{source}: VIO timestamps go backwards")
            t, cov = t[keep], cov[keep]
            poses = [p for p, k in zip(poses, keep, strict=True) if k]
        return cls(t, poses, cov)

    def bracket(self, t: float, max_gap_s: float) -> tuple[int, float] | None:
        """(k, α) with t = t_k + α (t_{k+1} − t_k), both neighbours within max_gap_s; None if unmatched."""
        k = int(np.searchsorted(self.t, t, side="right")) - 1
        if k < 0 or k >= len(self.t) - 1:
            if k == len(self.t) - 1 and abs(self.t[k] - t) < 1e-9:
                return k - 1, 1.0
            return None
        t0, t1 = self.t[k], self.t[k + 1]
        if t - t0 > max_gap_s or t1 - t > max_gap_s:
            return None
        return k, (t - t0) / (t1 - t0)

    def relative(self, k: int, alpha: float) -> gtsam.Pose3:
        """δ = V_k⁻¹ · V(t_k + α Δt): the interpolated motion from keyframe k."""
        step = self.poses[k].between(self.poses[k + 1])
        return gtsam.Pose3.Expmap(alpha * gtsam.Pose3.Logmap(step))
