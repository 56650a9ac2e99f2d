"""Landmarks: one per feature track, with a smoother key while it is in the window.

A track's landmark enters the smoother either from the aligned depth (one observation suffices: it
gets a virtual-stereo factor) or, without depth, once it has been seen from two keyframes with enough
parallax, triangulated with gtsam.triangulatePoint3 on the current pose estimates. Once the smoother
has marginalised a landmark's key (its last observation is older than the lag), a later observation
needs a new key (docs/DESIGN.md gtsam findings): `key_alive` says whether the old one may still be used.
Positions are world ENU [m].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gtsam
import numpy as np

L = gtsam.symbol_shorthand.L


@dataclass
class Landmark:
    """A feature track's landmark. `pending` holds depth-less observations (kf index, t [s], uv [px])
    not yet in the graph; `key` is the gtsam key while it lives in the smoother."""

    track_id: int
    key: int | None = None
    position_world: np.ndarray | None = None
    last_t: float = -np.inf
    observations: int = 0
    pending: list[tuple[int, float, np.ndarray]] = field(default_factory=list)
    bad: bool = False


class LandmarkMap:
    """Landmarks by track id, and the supply of fresh landmark keys."""

    def __init__(self) -> None:
        self._by_track: dict[int, Landmark] = {}
        self._next_key = 0

    def __len__(self) -> int:
        return len(self._by_track)

    def get(self, track_id: int) -> Landmark:
        lm = self._by_track.get(int(track_id))
        if lm is None:
            lm = self._by_track[int(track_id)] = Landmark(int(track_id))
        return lm

    def new_key(self, lm: Landmark) -> int:
        lm.key = L(self._next_key)
        self._next_key += 1
        lm.observations = 0
        return lm.key

    def keep_only(self, live_track_ids: np.ndarray) -> None:
        """Forget landmarks whose tracks died (their keys age out of the smoother on their own)."""
        live = set(int(i) for i in live_track_ids)
        for tid in [t for t in self._by_track if t not in live]:
            del self._by_track[tid]

    def clear(self) -> None:
        self._by_track.clear()

    @staticmethod
    def key_alive(lm: Landmark, t_now: float, lag_s: float, margin_s: float) -> bool:
        """Whether `lm.key` is still in the smoother at keyframe time `t_now` (conservatively)."""
        return lm.key is not None and lm.last_t > t_now - lag_s + margin_s
