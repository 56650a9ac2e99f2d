"""Seed sets: integers and "A-B" ranges; a study refuses tuning seeds unless allowed, then says so."""

from __future__ import annotations

import pytest

from skytwin.core.errors import ConfigError
from skytwin.study.seeds import check_seeds, load_seed_sets, parse_seeds


def test_parse_seed_entries() -> None:
    assert parse_seeds("1000-1003") == [1000, 1001, 1002, 1003]
    assert parse_seeds([5, "1-3", "3", " 7 - 8 "]) == [1, 2, 3, 5, 7, 8]
    assert parse_seeds(42) == [42]


@pytest.mark.parametrize("bad", ["5-3", "a-b", -1, True, [], "1-999999999", 1.5])
def test_bad_seed_entries(bad) -> None:
    with pytest.raises(ConfigError):
        parse_seeds(bad)


def test_shipped_seed_sets() -> None:
    sets = load_seed_sets()
    assert sets["tuning"] == list(range(100)) and sets["report"] == list(range(1000, 2000))


def test_tuning_seeds_refused_unless_allowed() -> None:
    sets = {"tuning": [0, 1, 2], "report": [1000]}
    assert check_seeds([1000], False, sets) is False
    with pytest.raises(ConfigError, match="--allow-tuning-seeds") as info:
        check_seeds([1, 1000], False, sets)
    assert "1" in str(info.value)
    assert check_seeds([1, 1000], True, sets) is True
