"""Level shifts in a GPS receiver's fixes against a filter's dead reckoning: a step fault's start and end.

The track y_k = fix_k − (the filter's dead-reckoned horizontal position), summed from fix-to-fix changes,
horizontal ENU [m], moves only with the receiver's own error: white noise, a slow error and any fault.
A step fault's start or end, and a slow fault's end, are level shifts in it. A shift is measured as the
median of `span` fixes from it on less the median of the `span` fixes before it, so one fix's white noise
does not decide it. The twin EKF (`TwinEkf._classify_onset`) reads an alarm's largest shift as a step's start
(its hold waits for a later shift to undo it) or, when it takes the fixes back to an earlier level, as a
slow fault's end (its hold ends on the fixes after it)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

#: how far back [s] a jump's level is compared with, to tell a slow fault's end from a step's start (`returned`)
LOOKBACKS_S = (30.0, 60.0, 90.0, 120.0)
#: a shift undoes an earlier one when their sum is within this fraction of the earlier's size: a step's start and
#: end are the same size
UNDO_FRACTION = 0.3
MAD_TO_SIGMA = 1.4826  #: a normal distribution's σ per median absolute deviation


@dataclass
class FixJumps:
    """The track of fix-minus-dead-reckoning values and the shifts in it (module docstring)."""

    span: int = 3  #: fixes each side of a shift
    keep: int = 1500  #: fixes kept (25 min at 1 Hz: longer than any hold)
    #: (index, t [s], y [m, ENU horizontal]) per fix, index counting every fix added
    track: deque[tuple[int, float, np.ndarray]] = field(default_factory=deque)

    def __post_init__(self) -> None:
        self.track = deque(self.track, maxlen=self.keep)
        self.count = 0

    def add(self, t: float, change: np.ndarray | None) -> int:
        """Append a fix whose change since the previous one, less the dead reckoning's, is `change` [m] (None: the
        track starts again at 0)."""
        y = np.zeros(2) if change is None or not self.track else self.track[-1][2] + np.asarray(change, dtype=float)
        if change is None:
            self.track.clear()
        self.track.append((self.count, float(t), y))
        self.count += 1
        return self.count - 1

    def _values(self, first: int, last: int) -> list[np.ndarray]:
        return [y for i, _t, y in self.track if first <= i < last]

    def shift(self, index: int, span: int | None = None) -> tuple[np.ndarray, int] | None:
        """The level shift [m] at fix `index` (its first fix after the change), over `span` fixes each side
        (default `self.span`), and how many fixes after it went into it; None without a fix on both sides."""
        span = self.span if span is None else span
        before, after = self._values(index - span, index), self._values(index, index + span)
        if not before or not after:
            return None
        return np.median(after, axis=0) - np.median(before, axis=0), len(after)

    def shift_scatter(self, last: int = 120) -> float | None:
        """The robust σ [m] of the shift at a fix, over the last `last` fixes (1.4826 × the median absolute
        deviation per horizontal axis, their mean): how far the level moves over a span by the receiver's own
        noise, measured on the data rather than taken from its eph. A fault's few shifts do not move a median.
        None with fewer than 20 shifts to look at."""
        ys = np.array([y for _i, _t, y in list(self.track)[-(last + 2 * self.span - 1):]])
        if len(ys) < 20 + 2 * self.span - 1:
            return None
        level = np.median(sliding_window_view(ys, self.span, axis=0), axis=2)  # level[j]: fixes j … j + span − 1
        shifts = level[self.span:] - level[:-self.span]
        deviation = np.abs(shifts - np.median(shifts, axis=0))
        return float(np.mean(MAD_TO_SIGMA * np.median(deviation, axis=0)))

    def undo_tolerance(self, size_m: float, span: int | None = None) -> float:
        """How near [m] to zero a shift and the one undoing it must sum, for shifts of up to `size_m`: the same size
        to `UNDO_FRACTION`, or to 3 σ of the sum of two shifts' noise as the fixes show it (`shift_scatter`: each
        shift is two medians of noisy fixes), but never more than half the size (a shift half as large is not
        its undoing). Shifts measured over `span` fixes each side (default `self.span`) have that noise scaled by
        √(self.span / span): a median of more white fixes."""
        scatter = self.shift_scatter()
        span = self.span if span is None else span
        noise = 0.0 if scatter is None else 3.0 * float(np.sqrt(2.0 * self.span / span)) * scatter
        return max(UNDO_FRACTION * size_m, min(noise, 0.5 * size_m))

    def level_before(self, t: float) -> np.ndarray | None:
        """The track's level [m] (the median of the `span` fixes) just before `t` [s], or None."""
        ys = [y for _i, ti, y in self.track if ti < t][-self.span:]
        return np.median(ys, axis=0) if ys else None

    def time_of(self, index: int) -> float:
        return next((t for i, t, _y in self.track if i == index), float("nan"))

    def candidates(self, since_t: float, min_step_m: float, after_index: int = -1) -> list[int]:
        """Fixes since `since_t` (and after `after_index`) that moved more than `min_step_m` from the one before."""
        out, previous = [], None
        for i, t, y in self.track:
            moved = previous is not None and float(np.linalg.norm(y - previous)) > min_step_m
            if moved and t >= since_t and i > after_index:
                out.append(i)
            previous = y
        return out

    def largest(self, since_t: float, min_step_m: float) -> tuple[int, np.ndarray] | None:
        """The largest shift among the candidate fixes since `since_t`, or None."""
        best = None
        for i in self.candidates(since_t, min_step_m):
            measured = self.shift(i)
            if measured is not None and (best is None or np.linalg.norm(measured[0]) > np.linalg.norm(best[1])):
                best = (i, measured[0])
        return best

    def returned(self, index: int, shift: np.ndarray, lookbacks_s: tuple[float, ...], since_t: float = -np.inf,
                 within: float = 0.3) -> float | None:
        """The first lookback L [s] for which the shift at `index` took the fixes back, along its own direction, to
        within `within` × the shift of their level L before it (the end of a slow fault the filter had followed: a
        ramp moves the track as far as it then jumps back); None when it did not (a step fault's start, or the
        receiver's own slow error meanwhile). Levels from before `since_t` [s] are not looked at (an earlier
        fault's)."""
        t_index = self.time_of(index)
        after = self._values(index, index + self.span)
        size = float(np.linalg.norm(shift))
        if not after or size == 0.0:
            return None
        direction, level = np.asarray(shift, dtype=float) / size, np.median(after, axis=0)
        for lookback in lookbacks_s:
            start = max(since_t, t_index - lookback - self.span)
            then = [y for _i, t, y in self.track if start <= t < t_index - lookback]
            if then and abs(float((level - np.median(then, axis=0)) @ direction)) < within * size:
                return lookback
        return None

    def undoing(self, opened: int, opening: np.ndarray, tolerance_m: float) -> int | None:
        """The first fix after `opened` where a shift of more than `tolerance_m`, measured over a full `span`,
        brings the track back to within `tolerance_m` of its level before the `opening` shift; None so far."""
        for i in self.candidates(-np.inf, tolerance_m, after_index=opened + self.span - 1):
            measured = self.shift(i)
            if (measured is not None and measured[1] == self.span and np.linalg.norm(measured[0]) > tolerance_m
                    and np.linalg.norm(opening + measured[0]) <= tolerance_m):
                return i
        return None
