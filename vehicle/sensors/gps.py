"""GNSS receiver model: WGS-84 fixes with a white + Gauss–Markov error, DOP from a real sky, faults.

Error in world ENU at fix k (time of validity t_k):
    e_k = diag(σ_h·kh, σ_h·kh, σ_v·kv) · (√w·n_k + √(1−w)·g_k) + fault(t_k)
with n white N(0, 1), g a unit-σ first-order Gauss–Markov (τ = `bias_tau_s`), w the white share of
the variance, and kh = HDOP/HDOP_open, kv = VDOP/VDOP_open the dilution relative to the same
constellation seen in open sky. So in open sky the per-axis 1-σ is exactly `horizontal_sigma_m` /
`vertical_sigma_m` (defaults from the u-blox NEO-M8 data sheet, see skytwin.core.scenario), and near
buildings, where walls hide satellites, HDOP, the error and the reported eph grow together.
Reported eph/epv are these 1-σ per-axis values (× `reported_sigma_scale`, 1 by default); faults are added
on top and NOT reflected in them.

With `quality` (a `GpsQuality`, `sensor_realism: on`), the sky is no longer normalised away and the
receiver no longer knows its own error:
- the dilution is relative to the open-sky HDOP/VDOP at t = 0, so the error and eph move with the
  constellation's geometry even in open sky;
- a multipath factor exp(σ_m·g_m), with g_m a unit Gauss–Markov (τ_m), scales the true error;
- the reported eph/epv is the true 1-σ times exp(σ_e·g_e + σ_e²) (a second Gauss–Markov, τ_e). That is an
  estimate off by about ±σ_e, biased so that E[σ²/eph²] = 1: the fixes stay consistent with their eph on
  average (NEES ≈ 3), but not fix by fix.

Satellites: ≥ `min_sats_3d` visible → 3-D fix (fix_type 3); exactly 3 → 2-D fix (fix_type 2, vertical
error ×3); fewer → no fix. Outages → no fix. `fix()` returns None when there is no fix.
Random numbers: 6 normals per call (3 white, 3 GM), drawn even without a fix, so outages and
buildings never shift the error sequence of the other fixes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pymap3d

from skytwin.core.errors import SensorError
from skytwin.core.measurements import BodyState, GpsFix
from skytwin.core.scenario import GpsConfig, GpsFaultConfig, Origin
from skytwin.vehicle.sensors.sky import (
    BuildingFootprint,
    BuildingSkyMask,
    Constellation,
    SkyMask,
    dilution_of_precision,
    open_sky,
)

FIX_NONE, FIX_2D, FIX_3D = 0, 2, 3  # MAVLink GPS_FIX_TYPE


class GpsQuality:
    """Multipath and the receiver's imperfect error estimate (module docstring), from its own Generator.

    Defaults: multipath σ_m 0.25 with τ_m 30 s (a few-metre reflection environment changes over tens of
    seconds at walking-to-drone speeds); eph estimation error σ_e 0.2 with τ_e 10 s (u-blox's hAcc is a
    filter output that tracks the error only loosely).
    """

    def __init__(self, rng: np.random.Generator, multipath_sigma: float = 0.25, multipath_tau_s: float = 30.0,
                 estimate_sigma: float = 0.2, estimate_tau_s: float = 10.0) -> None:
        self._rng = rng
        self.sigma = np.array([multipath_sigma, estimate_sigma])
        self.tau_s = np.array([multipath_tau_s, estimate_tau_s])
        self._g = rng.standard_normal(2)  # stationary start
        self._t_last: float | None = None
        self.reference_dop: tuple[float, float] | None = None  #: open-sky (HDOP, VDOP) at the first fix

    def step(self, t: float) -> tuple[float, float]:
        """(true-error factor, reported/true factor) at t; two normals per call."""
        draws = self._rng.standard_normal(2)
        dt = 0.0 if self._t_last is None else max(0.0, t - self._t_last)
        self._t_last = t
        phi = np.exp(-dt / self.tau_s)
        self._g = phi * self._g + np.sqrt(1.0 - phi * phi) * draws
        multipath = float(np.exp(self.sigma[0] * self._g[0]))
        estimate = float(np.exp(self.sigma[1] * self._g[1] + self.sigma[1] ** 2))
        return multipath, estimate


class GpsModel:
    """A seeded GNSS receiver around the scenario's geodetic origin.

    Args:
        config: the scenario's `gps` section.
        origin: the world ENU frame's WGS-84 origin.
        rng: the receiver's Generator (e.g. `scenario.rng("gps0")`); the constellation is drawn from it first.
        sky: a SkyMask callable, or building footprints, or None for open sky.
        noise: False → no random error (faults still apply), for signature tests.
    """

    def __init__(self, config: GpsConfig, origin: Origin, rng: np.random.Generator,
                 sky: SkyMask | Sequence[BuildingFootprint] | None = None, noise: bool = True,
                 quality: GpsQuality | None = None) -> None:
        self.config = config
        self.quality = quality
        self.origin = origin
        self._rng = rng
        self._noise = noise
        if sky is None:
            self._sky: SkyMask = open_sky
        elif callable(sky):
            self._sky = sky
        else:
            self._sky = BuildingSkyMask(list(sky))
        self.constellation = Constellation(config.num_satellites, config.elevation_mask_deg, rng)
        self._gm = rng.standard_normal(3)  # stationary start
        self._t_last: float | None = None
        self.last_error_enu = np.zeros(3)  # truth: the random error of the last call (no faults)

    @property
    def latency_s(self) -> float:
        return float(self.config.latency_s)

    @property
    def faults(self) -> list[GpsFaultConfig]:
        return list(self.config.faults)

    def fault_offset(self, t: float) -> np.ndarray:
        """Sum of the active faults' ENU offsets [m] at t."""
        total = np.zeros(3)
        for fault in self.config.faults:
            total += fault.offset_enu(t)
        return total

    def in_outage(self, t: float) -> bool:
        return any(w.contains(t) for w in self.config.outages)

    def sky_state(self, t: float, position_enu: np.ndarray) -> tuple[int, float, float, float, float]:
        """(visible satellites, HDOP, VDOP, HDOP_open, VDOP_open) at t for an antenna at `position_enu`."""
        az, el = self.constellation.directions(t)
        hdop0, vdop0 = dilution_of_precision(az, el)
        blocked = np.asarray(self._sky(np.asarray(position_enu, float), az, el), dtype=bool)
        visible = ~blocked
        n = int(visible.sum())
        if n >= 4:
            hdop, vdop = dilution_of_precision(az[visible], el[visible])
        elif n == 3:
            hdop, vdop = 3.0 * hdop0, float("inf")  # 2-D fix: altitude is held, horizontal degraded
        else:
            hdop, vdop = float("inf"), float("inf")
        return n, hdop, vdop, hdop0, vdop0

    def fix(self, state: BodyState) -> GpsFix | None:
        """The fix valid at `state.t` (delivered `latency_s` later), or None without a fix."""
        # snap to the dataset's integer-ns grid, so a fix at k·dt = 44.999999999999993 s is the 45 s fix
        # in windows and timestamps alike
        t = round(float(state.t) * 1e9) / 1e9
        p = np.asarray(state.position_world, dtype=float)
        if not np.isfinite(p).all() or not np.isfinite(t):
            raise SensorError(f"GpsModel: non-finite truth at t={t}: position {p.tolist()}")
        c = self.config
        draws = self._rng.standard_normal(6)
        dt = 0.0 if self._t_last is None else max(0.0, t - self._t_last)
        self._t_last = t
        phi = float(np.exp(-dt / c.bias_tau_s))
        self._gm = phi * self._gm + np.sqrt(1.0 - phi * phi) * draws[3:]
        unit = np.sqrt(c.white_fraction) * draws[:3] + np.sqrt(1.0 - c.white_fraction) * self._gm
        n, hdop, vdop, hdop0, vdop0 = self.sky_state(t, p)
        multipath, estimate = 1.0, 1.0
        if self.quality is not None:  # stepped even without a fix, like the error above
            if self.quality.reference_dop is None:
                self.quality.reference_dop = (hdop0, vdop0)
            hdop0, vdop0 = self.quality.reference_dop
            multipath, estimate = self.quality.step(t)
        if self.in_outage(t) or n < 3:
            self.last_error_enu = np.full(3, np.nan)
            return None
        fix_type = FIX_3D if n >= c.min_sats_3d else FIX_2D
        kh = hdop / hdop0
        kv = vdop / vdop0 if fix_type == FIX_3D else 3.0 * kh
        eph = c.horizontal_sigma_m * kh * multipath
        epv = c.vertical_sigma_m * kv * multipath
        error = unit * np.array([eph, eph, epv]) if self._noise else np.zeros(3)
        scale = estimate * c.reported_sigma_scale
        eph, epv = eph * scale, epv * scale  # what the receiver reports
        self.last_error_enu = error
        measured = p + error + self.fault_offset(t)
        lat, lon, alt = pymap3d.enu2geodetic(
            measured[0], measured[1], measured[2], self.origin.latitude, self.origin.longitude, self.origin.altitude
        )
        return GpsFix(t=t, latitude_deg=float(lat), longitude_deg=float(lon), altitude_m=float(alt),
                      eph_m=float(eph), epv_m=float(epv), hdop=float(hdop), num_sats=n, fix_type=fix_type)


def fix_to_enu(fix: GpsFix, origin: Origin) -> np.ndarray:
    """A fix's position in the world ENU frame of `origin` [m]."""
    e, n, u = pymap3d.geodetic2enu(fix.latitude_deg, fix.longitude_deg, fix.altitude_m,
                                   origin.latitude, origin.longitude, origin.altitude)
    return np.array([float(e), float(n), float(u)])
