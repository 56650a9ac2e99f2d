"""Visual frontend: ORB corners bucketed over a grid, tracked frame to frame with pyramidal KLT.

Per frame: KLT from the previous grey image (forward and backward; a track is kept if it comes back
within `fb_max_error_px`), then fundamental-matrix RANSAC between the two frames rejects outliers.
`redetect` adds ORB keypoints (FAST + Harris ranking, OpenCV's ORB) in cells away from live tracks,
best response per cell first, so the features spread over the image. Track ids are unique and
increasing. Pixel coordinates are (u, v) of the camera image as it comes (distorted); the estimator maps
them to ideal pinhole pixels through the camera model (`skytwin.core.camera_model`) before the backend.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from skytwin.vio.options import FrontendOptions


@dataclass
class TrackSet:
    """Live tracks on the latest frame: ids (N, int64) and pixel positions (N×2, float32)."""

    ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    uv: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.float32))

    def __len__(self) -> int:
        return len(self.ids)


@dataclass
class FrontendStats:
    """Counts and summed wall time [s] per stage."""

    frames: int = 0
    detections: int = 0
    lost_frames: int = 0
    time_orb_s: float = 0.0
    time_tracking_s: float = 0.0


class Frontend:
    """ORB + KLT tracker over grey frames."""

    def __init__(self, options: FrontendOptions) -> None:
        self.options = options
        self.tracks = TrackSet()
        self.stats = FrontendStats()
        self._prev: np.ndarray | None = None
        self._next_id = 0
        self._orb = cv2.ORB_create(nfeatures=4 * options.max_features, scaleFactor=1.2, nlevels=4,
                                   edgeThreshold=19, patchSize=19, fastThreshold=options.fast_threshold)
        self._klt = dict(winSize=(options.klt_window_px, options.klt_window_px), maxLevel=options.klt_levels,
                         criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01))

    def reset(self) -> None:
        """Forget every track (after a long camera gap or a lost frame)."""
        self.tracks = TrackSet()
        self._prev = None

    def track(self, gray: np.ndarray, H: np.ndarray | None = None) -> TrackSet:
        """Track the live features into `gray` (uint8 H×W); returns the surviving tracks.

        `H` (3×3, optional) predicts where each feature moves (the gyro's rotation homography K·R·K⁻¹):
        KLT starts from it, so fast rotations stay inside the pyramid's reach."""
        t0 = time.perf_counter()
        self.stats.frames += 1
        if self._prev is None or len(self.tracks) == 0 or self._prev.shape != gray.shape:
            self._prev = gray
            self.tracks = TrackSet()
            self.stats.time_tracking_s += time.perf_counter() - t0
            return self.tracks
        p0 = self.tracks.uv.reshape(-1, 1, 2)
        if H is not None and np.isfinite(H).all():
            guess = cv2.perspectiveTransform(p0, H).astype(np.float32)
            p1, st1, _ = cv2.calcOpticalFlowPyrLK(self._prev, gray, p0, guess, flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
                                                  **self._klt)
        else:
            p1, st1, _ = cv2.calcOpticalFlowPyrLK(self._prev, gray, p0, None, **self._klt)
        p0r, st2, _ = cv2.calcOpticalFlowPyrLK(gray, self._prev, p1, p0.copy(), flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
                                               **self._klt)
        p1 = p1.reshape(-1, 2)
        h, w = gray.shape
        fb = np.linalg.norm(p0r.reshape(-1, 2) - self.tracks.uv, axis=1)
        ok = ((st1.ravel() == 1) & (st2.ravel() == 1) & (fb < self.options.fb_max_error_px)
              & (p1[:, 0] >= 0) & (p1[:, 0] < w - 1) & (p1[:, 1] >= 0) & (p1[:, 1] < h - 1))
        idx = np.flatnonzero(ok)
        if len(idx) >= 12:
            _F, mask = cv2.findFundamentalMat(self.tracks.uv[idx], p1[idx], cv2.FM_RANSAC,
                                              self.options.ransac_threshold_px, 0.999)
            if mask is not None:
                idx = idx[mask.ravel() == 1]
        self.tracks = TrackSet(self.tracks.ids[idx], p1[idx].astype(np.float32))
        self._prev = gray
        self.stats.time_tracking_s += time.perf_counter() - t0
        return self.tracks

    def redetect(self, gray: np.ndarray, mask: np.ndarray | None = None) -> int:
        """Add ORB keypoints away from live tracks, bucketed over the grid; returns how many were added.

        `mask` (uint8 H×W, nonzero = allowed) restricts where new features may go (e.g. valid depth).
        """
        t0 = time.perf_counter()
        o = self.options
        h, w = gray.shape
        allowed = np.full((h, w), 255, np.uint8) if mask is None else mask.copy()
        radius = int(round(o.min_distance_px))
        for u, v in self.tracks.uv:
            cv2.circle(allowed, (int(u), int(v)), radius, 0, -1)
        keypoints = self._orb.detect(gray, allowed)
        self._prev = gray
        need = o.max_features - len(self.tracks)
        if not keypoints or need <= 0:
            self.stats.time_orb_s += time.perf_counter() - t0
            return 0
        pts = np.array([k.pt for k in keypoints], dtype=np.float32)
        resp = np.array([k.response for k in keypoints])
        cell = (np.minimum((pts[:, 1] * o.grid_rows / h).astype(int), o.grid_rows - 1) * o.grid_cols
                + np.minimum((pts[:, 0] * o.grid_cols / w).astype(int), o.grid_cols - 1))
        per_cell = int(np.ceil(o.max_features / (o.grid_cols * o.grid_rows)))
        occupied = np.zeros(o.grid_cols * o.grid_rows, int)
        if len(self.tracks):
            tu = self.tracks.uv
            tc = (np.minimum((tu[:, 1] * o.grid_rows / h).astype(int), o.grid_rows - 1) * o.grid_cols
                  + np.minimum((tu[:, 0] * o.grid_cols / w).astype(int), o.grid_cols - 1))
            occupied += np.bincount(tc, minlength=len(occupied))
        order = np.lexsort((-resp, cell))  # by cell, best response first
        chosen = []
        taken = occupied.copy()
        for i in order:
            c = cell[i]
            if taken[c] < per_cell:
                taken[c] += 1
                chosen.append(i)
        chosen = np.array(chosen[:need], dtype=int)
        if len(chosen) == 0:
            self.stats.time_orb_s += time.perf_counter() - t0
            return 0
        # drop near-duplicates among the new ones (ORB's pyramid finds the same corner at several scales)
        new_uv = pts[chosen]
        keep = _thin(new_uv, resp[chosen], o.min_distance_px)
        new_uv = new_uv[keep]
        new_ids = np.arange(self._next_id, self._next_id + len(new_uv), dtype=np.int64)
        self._next_id += len(new_uv)
        self.tracks = TrackSet(np.concatenate([self.tracks.ids, new_ids]),
                               np.concatenate([self.tracks.uv, new_uv]).astype(np.float32))
        self.stats.detections += len(new_uv)
        self.stats.time_orb_s += time.perf_counter() - t0
        return len(new_uv)


def _thin(uv: np.ndarray, response: np.ndarray, min_distance: float) -> np.ndarray:
    """Indices of a subset of `uv` with no two closer than `min_distance` (greedy by response)."""
    order = np.argsort(-response)
    cell = max(min_distance, 1.0)
    grid: dict[tuple[int, int], list[int]] = {}
    keep = []
    d2 = min_distance * min_distance
    for i in order:
        gx, gy = int(uv[i, 0] // cell), int(uv[i, 1] // cell)
        clash = False
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for j in grid.get((gx + dx, gy + dy), ()):
                    if (uv[i, 0] - uv[j, 0]) ** 2 + (uv[i, 1] - uv[j, 1]) ** 2 < d2:
                        clash = True
                        break
                if clash:
                    break
            if clash:
                break
        if not clash:
            grid.setdefault((gx, gy), []).append(i)
            keep.append(i)
    return np.array(sorted(keep), dtype=int)
