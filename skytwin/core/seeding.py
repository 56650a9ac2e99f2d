"""One numpy Generator per named stream, derived from the scenario seed.

Streams are independent and stable: the same (seed, name) always gives the same sequence, and adding a
new stream elsewhere never shifts an existing one (the name, not a call order, picks the child).

>>> a = stream_rng(7, "vehicle.wind.gusts").normal()
>>> b = stream_rng(7, "vehicle.wind.gusts").normal()
>>> a == b
True
"""

from __future__ import annotations

import zlib

import numpy as np

from skytwin.core.errors import ConfigError


def stream_rng(seed: int, stream: str) -> np.random.Generator:
    """A Generator for `stream` (e.g. "vehicle.params") of scenario `seed` (a non-negative int)."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ConfigError(f"seed: expected a non-negative integer, got {seed!r}")
    key = zlib.crc32(stream.encode("utf-8"))
    return np.random.default_rng(np.random.SeedSequence(entropy=int(seed), spawn_key=(key,)))
