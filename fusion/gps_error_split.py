"""The share of a receiver's reported variance that is slow, learned online from its fixes against a dead reckoning.

A fix's error is a slow part (a first-order Markov process, correlation time τ) plus a white part, both scaled by
the receiver's reported σ (eph). From one fix to the next (Δt ≈ 1 s ≪ τ) the slow part hardly moves, so the change
of (fix − dead reckoning), divided by the fixes' σ, has variance 2·w + 2·(1 − w)·(1 − φ), w the white share and
φ = e^(−Δt/τ); a dead reckoning as good as a VIO's adds next to nothing over one second. The variance is measured
robustly (1.4826 × the median absolute deviation per horizontal axis), so a step fault's start and end, and the
jumps of the slow part when the eph changes, do not move it. It trusts the eph as the total, as
`fusion.gps_imu.estimate_gps_bias_share` does: a receiver that misstates its σ by a factor is read as a different
split, not as a different total.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from skytwin.fusion.fix_jumps import MAD_TO_SIGMA


@dataclass
class SlowShareEstimator:
    """Normalised fix-to-fix changes of (fix − dead reckoning), and the slow share of eph² they imply."""

    tau_s: float  #: the slow part's assumed correlation time [s] (its own small share of each change)
    min_changes: int = 30  #: fewer changes than this: no estimate
    share_min: float = 0.05
    share_max: float = 0.95
    keep: int = 1500  #: changes kept (the newest)
    changes: deque[tuple[float, np.ndarray]] = field(default_factory=deque)  #: (Δt [s], change / σ, horizontal)

    def __post_init__(self) -> None:
        self.changes = deque(self.changes, maxlen=self.keep)

    def add(self, dt_s: float, change_m: np.ndarray, sigma_m: float) -> None:
        """One fix's horizontal change [m] less the dead reckoning's, `dt_s` after the previous fix, whose σ
        (the two fixes' eph, as √(½(σ₁² + σ₂²))) is `sigma_m`."""
        if dt_s > 0.0 and sigma_m > 0.0 and np.isfinite(change_m).all():
            self.changes.append((float(dt_s), np.asarray(change_m, dtype=float)[:2] / float(sigma_m)))

    def share(self) -> float | None:
        """The slow share of eph² (clipped to [`share_min`, `share_max`]), or None with too few changes."""
        if len(self.changes) < self.min_changes:
            return None
        values = np.array([c for _dt, c in self.changes])
        mad = np.median(np.abs(values - np.median(values, axis=0)), axis=0)
        variance = float(np.mean((MAD_TO_SIGMA * mad) ** 2))  # per axis, of a change / σ
        decay = 1.0 - float(np.exp(-np.median([dt for dt, _c in self.changes]) / self.tau_s))  # 1 − φ
        white = (0.5 * variance - decay) / (1.0 - decay)  # solves ½·var = w + (1 − w)(1 − φ)
        return float(np.clip(1.0 - white, self.share_min, self.share_max))
