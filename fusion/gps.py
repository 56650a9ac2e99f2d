"""GPS fixes → ENU positions [m] with per-axis 1-σ [m], after dropping what a fuser must not use.

The ENU origin is the dataset's `gps0/sensor.yaml` `origin` when given, else the first usable fix
(the paper's §3.2). Geodesy is pymap3d (WGS-84). Rows are dropped, counted and named in a report:
- malformed rows (too few columns, unparsable or non-finite values, latitude/longitude out of range,
  negative eph/epv): `EurocReader(on_error="skip")` skips them;
- fixes with `fix_type` < `min_fix_type` (0 = no fix, 1 = dead reckoning); a 2-D fix (2) keeps its
  horizontal position and gets a vertical σ of `TWO_D_SIGMA_UP_M`;
- duplicated rows (the reader drops and counts them; time going backwards is refused there, naming the row);
- fixes whose eph or epv is zero (an infinite weight is never meant).
Nothing usable left raises FusionError.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import pymap3d

from skytwin.core.errors import DatasetError, FusionError
from skytwin.core.measurements import GpsFix
from skytwin.io.euroc import EurocReader
from skytwin.io.rowcheck import DUPLICATE

log = logging.getLogger(__name__)

#: floor on eph/epv [m]: no receiver is better than this, and it keeps weights finite
MIN_SIGMA_M = 0.05
#: vertical 1-σ [m] given to a 2-D fix (its altitude is not measured)
TWO_D_SIGMA_UP_M = 1000.0


@dataclass
class GpsTrack:
    """N usable fixes: t [s] (time of validity), enu (N×3) [m] in the world ENU frame, sigma (N×3)
    1-σ per axis [m] (eph, eph, epv), and the geodetic origin {latitude, longitude, altitude}.

    Online, fixes are added one at a time with `append_fix` (`GpsTrack.empty(origin, latency)` to start)."""

    t: np.ndarray
    enu: np.ndarray
    sigma: np.ndarray
    origin: dict[str, float]
    latency_s: float = 0.0

    def __len__(self) -> int:
        return len(self.t)

    def covariance(self, i: int) -> np.ndarray:
        """3×3 ENU covariance [m²] of fix i."""
        return np.diag(self.sigma[i] ** 2)

    @classmethod
    def empty(cls, origin: dict[str, float], latency_s: float = 0.0) -> GpsTrack:
        return cls(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), dict(origin), float(latency_s))

    def append_fix(self, fix: GpsFix, min_fix_type: int = 2) -> str | None:
        """Add one fix as `load_gps` would keep it; returns why it was dropped (None if kept)."""
        _kept, dropped = select_fixes([fix], min_fix_type)
        if not dropped and len(self.t) and not fix.t > self.t[-1]:
            dropped = [("timestamp not increasing", f"t={fix.t:.9f} after t={self.t[-1]:.9f}")]
        if dropped:
            return f"{dropped[0][0]} ({dropped[0][1]})"
        enu = to_enu([fix.latitude_deg], [fix.longitude_deg], [fix.altitude_m], self.origin)
        self.t = np.append(self.t, float(fix.t))
        self.enu = np.vstack([self.enu, enu])
        self.sigma = np.vstack([self.sigma, fix_sigmas([fix])])
        return None


@dataclass
class GpsReport:
    """What loading dropped: (reason, detail) per dropped fix, and the totals."""

    read: int = 0
    used: int = 0
    dropped: list[tuple[str, str]] = field(default_factory=list)
    origin_source: str = ""

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for reason, _ in self.dropped:
            out[reason] = out.get(reason, 0) + 1
        return out

    def message(self) -> str:
        if not self.dropped:
            return f"gps0: {self.used} fixes used"
        parts = ", ".join(f"{n} {reason}" for reason, n in sorted(self.counts().items()))
        return f"gps0: {self.used} fixes used, {len(self.dropped)} skipped ({parts})"


def to_enu(lat_deg, lon_deg, alt_m, origin: dict[str, float]) -> np.ndarray:
    """Geodetic (deg, deg, m above the ellipsoid) → ENU [m] at `origin` (pymap3d, WGS-84); N×3."""
    e, n, u = pymap3d.geodetic2enu(np.asarray(lat_deg, dtype=float), np.asarray(lon_deg, dtype=float),
                                   np.asarray(alt_m, dtype=float), origin["latitude"], origin["longitude"],
                                   origin["altitude"])
    return np.column_stack([np.atleast_1d(e), np.atleast_1d(n), np.atleast_1d(u)])


def fix_sigmas(fixes: list[GpsFix]) -> np.ndarray:
    """Per-axis 1-σ [m] (N×3: eph, eph, epv) of fixes, floored; a 2-D fix's vertical is unmeasured."""
    return np.maximum(np.array([[f.eph_m, f.eph_m, f.epv_m if f.fix_type >= 3 else TWO_D_SIGMA_UP_M]
                                for f in fixes], dtype=float).reshape(-1, 3), MIN_SIGMA_M)


def select_fixes(fixes: list[GpsFix], min_fix_type: int = 2) -> tuple[list[GpsFix], list[tuple[str, str]]]:
    """Keep fixes with fix_type ≥ `min_fix_type`, strictly increasing t and positive eph/epv."""
    kept: list[GpsFix] = []
    dropped: list[tuple[str, str]] = []
    for fix in fixes:
        if fix.fix_type < min_fix_type:
            dropped.append((f"fix_type below {min_fix_type}", f"t={fix.t:.3f} fix_type={fix.fix_type}"))
        elif kept and not fix.t > kept[-1].t:
            dropped.append(("timestamp not increasing", f"t={fix.t:.9f} after t={kept[-1].t:.9f}"))
        elif not (fix.eph_m > 0 and fix.epv_m > 0):
            dropped.append(("zero eph/epv", f"t={fix.t:.3f} eph={fix.eph_m} epv={fix.epv_m}"))
        else:
            kept.append(fix)
    return kept, dropped


class GpsUnreadableError(FusionError):
    """gps0/data.csv is damaged (not a table, time going backwards): an error even where GPS is optional."""


def load_gps(reader: EurocReader, min_fix_type: int = 2) -> tuple[GpsTrack, GpsReport]:
    """Read, clean and convert a dataset's gps0 (see the module docstring). Logs one summary line."""
    if not reader.has("gps0"):
        raise FusionError(f"{reader.root}: no gps0/data.csv; GPS fusion needs GPS fixes")
    report = GpsReport()
    lenient = EurocReader(reader.root, t0_ns=reader.t0_ns, on_error="skip")
    try:
        fixes = lenient.gps()
    except DatasetError as error:
        raise GpsUnreadableError(f"gps0 unreadable: {error}") from None
    gps_file = str(lenient.root / "gps0" / "data.csv")
    for path, number, reason in lenient.report.skipped:
        if path == gps_file:
            report.dropped.append((DUPLICATE if reason == DUPLICATE else "malformed row", f"line {number}: {reason}"))
    report.read = len(fixes) + len(report.dropped)
    kept, dropped = select_fixes(fixes, min_fix_type)
    report.dropped.extend(dropped)
    report.used = len(kept)
    for reason, detail in report.dropped[:20]:
        log.warning("gps0: skipped fix (%s): %s", reason, detail)
    if not kept:
        raise FusionError(f"{gps_file}: no usable GPS fix left ({report.message()})")
    origin = reader.origin
    if origin is not None:
        report.origin_source = "gps0/sensor.yaml"
    else:
        origin = {"latitude": kept[0].latitude_deg, "longitude": kept[0].longitude_deg,
                  "altitude": kept[0].altitude_m}
        report.origin_source = f"first usable fix (t={kept[0].t:.3f} s)"
    enu = to_enu([f.latitude_deg for f in kept], [f.longitude_deg for f in kept], [f.altitude_m for f in kept], origin)
    sigma = fix_sigmas(kept)
    track = GpsTrack(np.array([f.t for f in kept]), enu, sigma, origin, reader.gps_latency_s)
    (log.warning if report.dropped else log.info)("%s; ENU origin from %s", report.message(), report.origin_source)
    return track, report
