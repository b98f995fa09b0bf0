"""The report's statistics: Student-t intervals over seeds and the efficiency gain's bootstrap."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

# Two-sided level of every interval in the report (Student t over seeds, bootstrap percentiles).
CONFIDENCE = 0.95
# Bootstrap resamples for the efficiency gain's interval: 10k puts the percentile estimates'
# own Monte-Carlo error well below the interval's width at these sample sizes.
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0  # fixed so that the same runs give the same report


@dataclass(frozen=True)
class Interval:
    mean: float
    low: float
    high: float
    n: int

    def as_dict(self, values: Sequence[float] | None = None) -> dict[str, Any]:
        out = {"mean": self.mean, "low": self.low, "high": self.high, "n": self.n}
        if values is not None:
            out["values"] = [float(v) for v in values]
        return out


def t_interval(values: Sequence[float], confidence: float = CONFIDENCE) -> Interval:
    """Mean and two-sided Student-t interval (n - 1 degrees of freedom, sample sd); NaN bounds
    for fewer than two values."""
    from scipy import stats

    x = np.asarray(values, dtype=float)
    n = int(x.size)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    mean = float(x.mean())
    if n < 2:
        return Interval(mean, math.nan, math.nan, n)
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return Interval(mean, mean - half, mean + half, n)


def efficiency_gain(efficiency: Sequence[float], height: Sequence[float], *,
                    confidence: float = CONFIDENCE, resamples: int = BOOTSTRAP_RESAMPLES,
                    seed: int = BOOTSTRAP_SEED) -> dict[str, Any]:
    """``mean(efficiency) / mean(height) - 1`` with a percentile bootstrap interval (each group
    resampled with replacement on its own, ``resamples`` times, RNG ``seed``) and Welch's t-test
    p-value of the two means (``scipy.stats.ttest_ind(equal_var=False)``)."""
    from scipy import stats

    a = np.asarray(efficiency, dtype=float)
    b = np.asarray(height, dtype=float)
    out: dict[str, Any] = {"gain": math.nan, "low": math.nan, "high": math.nan,
                           "p_value": math.nan, "n_efficiency": int(a.size),
                           "n_height": int(b.size)}
    if not a.size or not b.size or b.mean() == 0:
        return out
    out["gain"] = float(a.mean() / b.mean() - 1)
    rng = np.random.default_rng(seed)
    ma = a[rng.integers(0, a.size, (resamples, a.size))].mean(axis=1)
    mb = b[rng.integers(0, b.size, (resamples, b.size))].mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = ma / mb - 1
    ratio = ratio[np.isfinite(ratio)]
    if ratio.size:
        out["low"], out["high"] = (float(q) for q in np.quantile(
            ratio, [0.5 - confidence / 2, 0.5 + confidence / 2]))
    if a.size >= 2 and b.size >= 2:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # zero variance in both -> NaN
            out["p_value"] = float(stats.ttest_ind(a, b, equal_var=False).pvalue)
    return out
