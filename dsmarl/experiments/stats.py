"""Confidence intervals over seeds and the verdict rule for the paper's claims.

    interval = bootstrap_ci([0.91, 0.88, 0.93])          # Interval(mean, low, high)
    claim_verdict(ds, plain, ">", margin=0.0)              # 'holds' | 'fails' | 'undecided'

The interval is a 95% percentile bootstrap of the mean (scipy.stats.bootstrap, seeded). Percentile
rather than BCa because the report has few seeds (the paper's 3): BCa's acceleration is a
jackknife estimate from those 3 values, and BCa returns NaN or warns when the data are degenerate
(all seeds equal, common for a 0.000 success rate at small budgets), while the percentile interval
is always defined and always lies within [min, max] of the data. With 3 seeds any bootstrap
interval is narrow (it cannot reach beyond the observed values), so a verdict from 3 seeds is
evidence, not proof; more seeds (--seeds) make it sharper.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy import stats

Verdict = Literal["holds", "fails", "undecided"]


@dataclass(frozen=True)
class Interval:
    """Mean over seeds and its confidence interval [low, high]."""

    mean: float
    low: float
    high: float

    def to_dict(self) -> dict[str, float]:
        return {"mean": self.mean, "low": self.low, "high": self.high}

    @classmethod
    def from_dict(cls, data: dict[str, float]) -> Interval:
        return cls(float(data["mean"]), float(data["low"]), float(data["high"]))


# scipy >= 1.15 takes `rng`; older releases (the package allows >= 1.11) only `random_state`.
_SEED_KEYWORD = "rng" if "rng" in inspect.signature(stats.bootstrap).parameters else "random_state"


def bootstrap_ci(
    values: Sequence[float],
    confidence: float = 0.95,
    seed: int = 0,
    n_resamples: int = 10_000,
) -> Interval:
    """Mean of `values` with its percentile-bootstrap confidence interval.

    One value, or all values equal, give the degenerate interval [v, v]: resampling cannot vary
    such data (scipy would warn), and reporting a width there would invent uncertainty the
    data do not show. The same `seed` gives the same interval. Raises ValueError when `values`
    is empty or holds a non-finite number.
    """
    data = np.asarray(list(values), dtype=float)
    if data.size == 0:
        raise ValueError("bootstrap_ci needs at least one value")
    if not np.all(np.isfinite(data)):
        raise ValueError(f"bootstrap_ci got a non-finite value: {data.tolist()}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    mean = float(np.mean(data))
    if data.size == 1 or np.all(data == data[0]):
        return Interval(mean, mean, mean)
    result = stats.bootstrap(
        (data,),
        np.mean,
        confidence_level=confidence,
        n_resamples=n_resamples,
        method="percentile",
        vectorized=True,
        **{_SEED_KEYWORD: np.random.default_rng(seed)},
    )
    low, high = float(result.confidence_interval.low), float(result.confidence_interval.high)
    # Guard against rounding putting the mean a hair outside its own interval.
    return Interval(mean, min(low, mean), max(high, mean))


def claim_verdict(left: Interval, right: Interval, op: str, margin: float = 0.0) -> Verdict:
    """Decide the claim `left OP right` (by more than `margin`) from two confidence intervals.

    For '>', the claimed difference is d = left - right, and the intervals bound it to
    [left.low - right.high, left.high - right.low]:
      holds      when the smallest plausible difference exceeds the margin:
                 left.low - right.high > margin;
      fails      when even the largest plausible difference does not exceed it:
                 left.high - right.low <= margin (margin 0: left.high <= right.low);
      undecided  otherwise (the intervals overlap, or the margin lies inside the bounds of d).
    '<' is the mirror image with d = right - left. The three cases partition every input, so a
    tie (two degenerate intervals at the same value, e.g. both rows at success 0.000) fails a
    strict claim rather than being undecided: the data show no difference at all.
    """
    if op == ">":
        smallest, largest = left.low - right.high, left.high - right.low
    elif op == "<":
        smallest, largest = right.low - left.high, right.high - left.low
    else:
        raise ValueError(f"op must be '>' or '<', got {op!r}")
    if margin < 0 or not math.isfinite(margin):
        raise ValueError(f"margin must be a finite number >= 0, got {margin}")
    if smallest > margin:
        return "holds"
    if largest <= margin:
        return "fails"
    return "undecided"
