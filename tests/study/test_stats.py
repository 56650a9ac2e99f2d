"""Statistics on synthetic metrics with known answers."""

from __future__ import annotations

import math

import pytest
from scipy import stats

from skytwin.study.stats import paired, summarize


def test_summary_known_answer() -> None:
    s = summarize([12, 10, 11], [3.0, 1.0, 2.0])
    half = stats.t.ppf(0.975, 2) * 1.0 / math.sqrt(3)
    assert s["n"] == 3 and s["mean"] == pytest.approx(2.0) and s["median"] == 2.0
    assert s["ci95"] == pytest.approx([2.0 - half, 2.0 + half])
    assert half == pytest.approx(2.4841, abs=1e-4)
    assert s["worst"] == {"seed": 12, "value": 3.0}


def test_summary_drops_missing_and_handles_one_value() -> None:
    s = summarize([1, 2, 3], [None, float("nan"), 4.0])
    assert s["n"] == 1 and s["mean"] == 4.0 and all(math.isnan(c) for c in s["ci95"])
    assert summarize([1], [None])["n"] == 0


def test_nees_worst_is_farthest_from_the_dof() -> None:
    s = summarize([1, 2, 3], [3.2, 1.0, 12.0], worst="ratio", target=3.0)
    assert s["worst"] == {"seed": 3, "value": 12.0}
    s = summarize([1, 2], [0.1, 12.0], worst="ratio", target=3.0)
    assert s["worst"]["seed"] == 1


def test_paired_known_answer() -> None:
    p = paired([1, 2, 3], [2.0, 4.0, 6.0], [3, 2, 1], [3.0, 2.0, 1.0])
    assert p["n"] == 3 and p["median_ratio"] == 2.0 and p["ci95"] == [2.0, 2.0]
    assert p["wilcoxon_p"] == pytest.approx(0.25)  # exact two-sided, 3 positive differences


def test_paired_bootstrap_is_seeded_and_brackets_the_median() -> None:
    a = [1.0, 2.0, 1.5, 0.8, 1.1, 0.9]
    b = [2.0, 2.0, 2.0, 2.0, 2.0, 2.0]
    p1 = paired(range(6), a, range(6), b)
    p2 = paired(range(6), a, range(6), b)
    assert p1 == p2
    assert p1["ci95"][0] <= p1["median_ratio"] <= p1["ci95"][1]
    assert p1["median_ratio"] == pytest.approx(0.525)
    assert p1["wilcoxon_p"] == pytest.approx(stats.wilcoxon(a, b).pvalue)


def test_paired_uses_common_seeds_only_and_nan_when_too_few() -> None:
    p = paired([1, 2], [1.0, 2.0], [2, 3], [4.0, 5.0])
    assert p["n"] == 1 and p["median_ratio"] == 0.5
    assert math.isnan(p["wilcoxon_p"]) and all(math.isnan(c) for c in p["ci95"])
    assert paired([], [], [], [])["n"] == 0
