"""Wall-clock pacing and progress bars for flights."""

from __future__ import annotations

import logging
import time

log = logging.getLogger(__name__)


class Pacer:
    """Wall-clock pacing at sensor rate for `--realtime` (a no-op otherwise): `wait(t)` sleeps until the
    stage's wall time since its first call reaches simulation time `t` minus the first t."""

    def __init__(self, enabled: bool, stage: str = "") -> None:
        self.enabled, self.stage = enabled, stage
        self._t0: tuple[float, float] | None = None
        self.max_lag_s = 0.0  #: how far the stage fell behind sensor time [s] (a machine too slow for real time)
        self._warned = False

    def wait(self, t: float) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if self._t0 is None:
            self._t0 = (now, t)
            return
        ahead = (t - self._t0[1]) - (now - self._t0[0])
        if ahead > 0:
            time.sleep(ahead)
        else:
            self.max_lag_s = max(self.max_lag_s, -ahead)
            if -ahead > 1.0 and not self._warned:
                self._warned = True
                log.warning("--realtime: stage %s is %.1f s behind sensor time (this machine is too slow or "
                            "too loaded to run it at sensor rate)", self.stage or "?", -ahead)


def progress_bar(progress: bool, desc: str, total: float, unit: str, leave: bool | None = True):
    """A tqdm bar over `total` `unit`s (disabled unless `progress`)."""
    from tqdm import tqdm

    fmt = "{l_bar}{bar}| {n:.1f}/{total:.0f} " + unit + " [{elapsed}<{remaining}]"
    return tqdm(total=total, desc=desc, unit=unit, disable=not progress, bar_format=fmt, leave=leave,
                mininterval=1.0)
