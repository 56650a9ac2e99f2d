"""Keyframe selection by time, parallax and track count."""

from __future__ import annotations

import numpy as np

from skytwin.vio.frontend import TrackSet
from skytwin.vio.options import KeyframeOptions


class KeyframePolicy:
    """Decides whether a tracked frame becomes a keyframe.

    A frame is a keyframe when `max_interval_s` has passed since the last one, or when at least
    `min_interval_s` has passed and either the median motion [px] of the tracks shared with the last
    keyframe exceeds `parallax_px` or fewer than `min_tracked_ratio` of its tracks survive.
    """

    def __init__(self, options: KeyframeOptions) -> None:
        self.options = options
        self._t: float | None = None
        self._ids = np.zeros(0, dtype=np.int64)
        self._uv = np.zeros((0, 2), dtype=np.float32)

    def mark(self, t: float, tracks: TrackSet) -> None:
        """Record the keyframe just made."""
        self._t = t
        self._ids = tracks.ids.copy()
        self._uv = tracks.uv.copy()

    def parallax(self, tracks: TrackSet, min_common: int = 8) -> float:
        """Median motion [px] of the tracks shared with the last keyframe; inf with fewer than `min_common`."""
        common, i_old, i_new = np.intersect1d(self._ids, tracks.ids, assume_unique=True, return_indices=True)
        if len(common) < min_common:
            return float("inf")
        return float(np.median(np.linalg.norm(self._uv[i_old] - tracks.uv[i_new], axis=1)))

    def is_keyframe(self, t: float, tracks: TrackSet) -> bool:
        if self._t is None:
            return True
        dt = t - self._t
        if dt >= self.options.max_interval_s - 1e-6:
            return True
        if dt < self.options.min_interval_s - 1e-6:
            return False
        if len(self._ids) == 0:
            return len(tracks) > 0
        common, i_old, i_new = np.intersect1d(self._ids, tracks.ids, assume_unique=True, return_indices=True)
        if len(common) < self.options.min_tracked_ratio * len(self._ids):
            return True
        parallax = float(np.median(np.linalg.norm(self._uv[i_old] - tracks.uv[i_new], axis=1)))
        return parallax > self.options.parallax_px
