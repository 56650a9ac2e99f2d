"""Barometer: ISA static pressure at the vehicle's altitude, white noise and a Gauss–Markov drift.

ISA troposphere (`skytwin.core.atmosphere`) at h = origin altitude + world z [m]
(the origin's ellipsoidal altitude is used as the geopotential altitude; the few tens of metres of
geoid separation are a constant offset a barometer's user removes anyway). About 12 Pa per metre near
sea level. Random numbers: 2 normals per sample (white, drift).
"""

from __future__ import annotations

import numpy as np

from skytwin.core.atmosphere import isa_altitude_m, isa_pressure_pa
from skytwin.core.measurements import BaroSample, BodyState
from skytwin.core.scenario import BaroConfig

__all__ = ["BaroModel", "isa_altitude_m", "isa_pressure_pa"]


class BaroModel:
    """A seeded barometer; `measure(state)` → BaroSample [Pa]. Samples assumed at `rate_hz`."""

    def __init__(self, config: BaroConfig, origin_altitude_m: float, rng: np.random.Generator,
                 noise: bool = True) -> None:
        self.config = config
        self.rate_hz = float(config.rate_hz)
        self._h0 = float(origin_altitude_m)
        self._rng = rng
        self._noise = noise
        self._phi = float(np.exp(-1.0 / (self.rate_hz * config.drift_tau_s)))
        self._drift = config.drift_sigma_pa * rng.standard_normal()

    @property
    def drift_pa(self) -> float:
        """Current true drift [Pa] (evaluation truth)."""
        return float(self._drift) if self._noise else 0.0

    def measure(self, state: BodyState) -> BaroSample:
        p = float(isa_pressure_pa(self._h0 + float(state.position_world[2])))
        white, drive = self._rng.standard_normal(2)
        self._drift = self._phi * self._drift + self.config.drift_sigma_pa * np.sqrt(1 - self._phi**2) * drive
        if self._noise:
            p += self._drift + self.config.noise_pa * white
        return BaroSample(float(state.t), float(p), float(self.config.temperature_c))
