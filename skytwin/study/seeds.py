"""Seed sets: integers and inclusive "A-B" ranges, and the shipped tuning/report split (assets/seeds.yaml)."""

from __future__ import annotations

import re
from collections.abc import Iterable
from importlib import resources
from pathlib import Path
from typing import Any

from skytwin.core.config import load_yaml
from skytwin.core.errors import ConfigError

_RANGE = re.compile(r"^\s*(\d+)\s*-\s*(\d+)\s*$")
MAX_SEEDS = 100_000  # a guard against a typo such as "1000-100000000"


def parse_seeds(value: Any, source: str = "seeds") -> list[int]:
    """Sorted unique seeds from an int, an "A-B" string, or a list of those; ConfigError naming the bad entry."""
    entries: Iterable[Any] = value if isinstance(value, list | tuple) else [value]
    seeds: set[int] = set()
    for entry in entries:
        if isinstance(entry, bool):
            raise ConfigError(f"{source}: {entry!r} is not a seed (an integer >= 0 or an 'A-B' range)")
        if isinstance(entry, int):
            if entry < 0:
                raise ConfigError(f"{source}: seed {entry} must be >= 0")
            seeds.add(entry)
            continue
        if isinstance(entry, str) and entry.strip().isdigit():
            seeds.add(int(entry))
            continue
        match = _RANGE.match(entry) if isinstance(entry, str) else None
        if match is None:
            raise ConfigError(f"{source}: {entry!r} is not a seed (an integer >= 0 or an 'A-B' range)")
        low, high = int(match[1]), int(match[2])
        if low > high:
            raise ConfigError(f"{source}: range {entry!r} has its low end above its high end")
        if high - low + 1 > MAX_SEEDS:
            raise ConfigError(f"{source}: range {entry!r} has more than {MAX_SEEDS} seeds")
        seeds.update(range(low, high + 1))
    if not seeds:
        raise ConfigError(f"{source}: no seeds given")
    return sorted(seeds)


def shipped_seeds_path() -> Path:
    return Path(str(resources.files("skytwin.assets") / "seeds.yaml"))


def load_seed_sets(path: str | Path | None = None) -> dict[str, list[int]]:
    """{"tuning": [...], "report": [...]} from assets/seeds.yaml (or `path`)."""
    path = Path(path) if path is not None else shipped_seeds_path()
    data = load_yaml(path)
    if not isinstance(data, dict) or not {"tuning", "report"} <= set(data):
        raise ConfigError(f"{path}: expected a mapping with 'tuning' and 'report' seed lists")
    return {name: parse_seeds(data[name], f"{path}: {name}") for name in ("tuning", "report")}


def tuning_overlap(seeds: Iterable[int], sets: dict[str, list[int]]) -> list[int]:
    """The seeds of `seeds` that are tuning seeds (sorted)."""
    tuning = set(sets["tuning"])
    return sorted(s for s in seeds if s in tuning)


def check_seeds(seeds: Iterable[int], allow_tuning: bool, sets: dict[str, list[int]] | None = None) -> bool:
    """True when the study uses tuning seeds (allowed); ConfigError when it does and `allow_tuning` is off."""
    sets = sets if sets is not None else load_seed_sets()
    overlap = tuning_overlap(seeds, sets)
    if overlap and not allow_tuning:
        shown = ", ".join(map(str, overlap[:5])) + (", …" if len(overlap) > 5 else "")
        raise ConfigError(f"seeds {shown}: tuning seeds (assets/seeds.yaml); report on report seeds, or pass "
                          "--allow-tuning-seeds to label the study as run on tuning seeds")
    return bool(overlap)
