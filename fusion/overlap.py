"""Do two streams cover the same stretch of time? Checked before fusing, so a short or shifted input is
blamed by name instead of surfacing later as an odd complaint about the other sensor.

A truncated imu0 used to read as "the GPS never moved", and a `--vio` file with shifted times as a
GPS problem. Times are seconds on the dataset's clock.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from skytwin.core.errors import FusionError

#: the fraction of the reference span an input must cover
MIN_OVERLAP = 0.9
#: slack [s] at either end (the VIO starts at its first keyframe, GPS ticks at 1 Hz)
SLACK_S = 2.0


def overlap_fraction(t: Sequence[float] | np.ndarray, reference: Sequence[float] | np.ndarray) -> float:
    """The fraction of `reference`'s time span that `t`'s span covers (0 if either is empty)."""
    if len(t) == 0 or len(reference) == 0:
        return 0.0
    a0, a1, b0, b1 = float(t[0]), float(t[-1]), float(reference[0]), float(reference[-1])
    if b1 - b0 <= 2 * SLACK_S:
        return 1.0 if a0 <= b0 + SLACK_S and a1 >= b1 - SLACK_S else 0.0
    covered = max(0.0, min(a1, b1) - max(a0, b0)) + min(2 * SLACK_S, max(0.0, a1 - a0))
    return min(1.0, covered / (b1 - b0))


def require_overlap(t: Sequence[float] | np.ndarray, reference: Sequence[float] | np.ndarray, source: str,
                    reference_name: str, minimum: float = MIN_OVERLAP) -> None:
    """FusionError naming `source` if its times cover less than `minimum` of `reference_name`'s span."""
    fraction = overlap_fraction(t, reference)
    if fraction >= minimum:
        return
    span = f"[{float(t[0]):.2f}, {float(t[-1]):.2f}] s" if len(t) else "no times"
    ref = f"[{float(reference[0]):.2f}, {float(reference[-1]):.2f}] s" if len(reference) else "no times"
    raise FusionError(f"{source}: its times {span} cover {fraction:.0%} of {reference_name} {ref} "
                      f"(need {minimum:.0%}); is it cut short, or are its timestamps shifted?")
