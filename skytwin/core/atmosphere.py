"""The ISA troposphere (ICAO Doc 7488, valid below 11 km): pressure ↔ geopotential altitude.

Shared by the barometer model (altitude → pressure) and the estimators that read a barometer (pressure →
altitude): the standard atmosphere is public knowledge, not a secret of the simulator.
    p(h) = 101325·(1 − 2.25577e−5·h)^5.25588 Pa   (about 12 Pa per metre near sea level)
"""

from __future__ import annotations

import numpy as np

from skytwin.core.errors import SensorError


def isa_pressure_pa(altitude_m: float | np.ndarray) -> float | np.ndarray:
    """ISA static pressure [Pa] at geopotential altitude [m] (troposphere)."""
    h = np.asarray(altitude_m, dtype=float)
    if np.any(h > 11000.0) or np.any(h < -1000.0):
        raise SensorError(f"isa_pressure_pa: altitude {h} m outside the ISA troposphere model (−1 km..11 km)")
    return 101325.0 * (1.0 - 2.25577e-5 * h) ** 5.25588


def isa_altitude_m(pressure_pa: float | np.ndarray) -> float | np.ndarray:
    """Inverse of `isa_pressure_pa` [m]."""
    return (1.0 - (np.asarray(pressure_pa, dtype=float) / 101325.0) ** (1.0 / 5.25588)) / 2.25577e-5
