"""Statistics over seeds: a metric's summary (mean with a Student-t 95 % CI, median, worst seed) and a
paired A/B comparison (median of the per-seed ratios A/B, a seeded bootstrap 95 % CI of that median, and
the Wilcoxon signed-rank p of A − B). Undefined numbers (too few seeds) are NaN; study.json writes them null.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats

NAN = float("nan")
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0  # fixed, so the CI is the same on every executor and rerun


def _clean(seeds: Sequence[int], values: Sequence[float | None]) -> tuple[np.ndarray, np.ndarray]:
    """Seeds and values with None/NaN dropped, sorted by seed (aggregates never depend on finishing order)."""
    pairs = sorted((int(s), float(v)) for s, v in zip(seeds, values, strict=True)
                   if v is not None and math.isfinite(float(v)))
    return np.array([p[0] for p in pairs], dtype=int), np.array([p[1] for p in pairs], dtype=float)


def summarize(seeds: Sequence[int], values: Sequence[float | None], worst: str = "max",
              target: float = 1.0) -> dict:
    """{n, mean, median, ci95: [lo, hi], worst: {seed, value}} over the finite values; `worst` "max" (an
    error: the largest is worst) or "ratio" (a consistency ratio: farthest from `target` in log terms)."""
    s, v = _clean(seeds, values)
    n = len(v)
    if n == 0:
        return {"n": 0, "mean": NAN, "median": NAN, "ci95": [NAN, NAN], "worst": {"seed": None, "value": NAN}}
    mean = float(np.mean(v))
    if n >= 2:
        sem = float(np.std(v, ddof=1)) / math.sqrt(n)
        half = float(stats.t.ppf(0.975, n - 1)) * sem
        ci = [mean - half, mean + half]
    else:
        ci = [NAN, NAN]
    if worst == "ratio":
        badness = np.abs(np.log(np.clip(v, 1e-300, None) / target))
    else:
        badness = v
    i = int(np.argmax(badness))  # the first (lowest seed) on ties
    return {"n": n, "mean": mean, "median": float(np.median(v)), "ci95": ci,
            "worst": {"seed": int(s[i]), "value": float(v[i])}}


def paired(seeds_a: Sequence[int], a: Sequence[float | None], seeds_b: Sequence[int],
           b: Sequence[float | None]) -> dict:
    """{n, median_ratio, ci95: [lo, hi], wilcoxon_p} of A vs B on the seeds both have (B > 0 for the ratio)."""
    sa, va = _clean(seeds_a, a)
    sb, vb = _clean(seeds_b, b)
    common = sorted(set(sa.tolist()) & set(sb.tolist()))
    x = np.array([va[sa.tolist().index(s)] for s in common], dtype=float)
    y = np.array([vb[sb.tolist().index(s)] for s in common], dtype=float)
    keep = y > 0
    ratios = x[keep] / y[keep]
    n = len(ratios)
    out = {"n": n, "median_ratio": float(np.median(ratios)) if n else NAN, "ci95": [NAN, NAN], "wilcoxon_p": NAN}
    if n >= 2 and np.ptp(ratios) > 0:
        result = stats.bootstrap((ratios,), np.median, n_resamples=BOOTSTRAP_RESAMPLES, method="percentile",
                                 rng=np.random.default_rng(BOOTSTRAP_SEED), vectorized=True)
        out["ci95"] = [float(result.confidence_interval.low), float(result.confidence_interval.high)]
    elif n >= 2:
        out["ci95"] = [float(ratios[0]), float(ratios[0])]
    diff = x[keep] - y[keep]
    if n >= 2 and np.any(diff != 0):
        out["wilcoxon_p"] = float(stats.wilcoxon(x[keep], y[keep]).pvalue)
    return out
