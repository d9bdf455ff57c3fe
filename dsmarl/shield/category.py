"""`Category`: one unsafety category of a dynamic shield, built in Python or from a spec's
`shield.categories` entry (the same object either way)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from dsmarl.core.registry import metrics

# metric(observations (B, n, D), actions (B, n, A), context) -> I_m (B, n); unsafe: I_m <= th_m
Metric = Callable[[np.ndarray, np.ndarray, Any], np.ndarray]


@dataclass(frozen=True)
class Category:
    """A category m: its safety metric I_m, its threshold th_m and Eq. (1)'s step and clamps.

    event: the task's real unsafety event that Eq. (1) counts for it (default: its name).
    minimum, on_grid: Eq. (1)'s floor and grid (dsmarl.shield.thresholds); their defaults are
    those of a spec_version 1 ThresholdSpec (a spec_version 2 spec floors at the metric's
    contact value and keeps the grid: `from_spec` carries both).
    """

    name: str
    metric: Metric
    threshold: float
    delta: float = 0.05
    event: str | None = None
    minimum: float | None = 0.0
    maximum: float | None = None
    on_grid: bool = False

    @property
    def counted_event(self) -> str:
        return self.event or self.name

    @classmethod
    def from_spec(cls, category: Any, minimum: float | None = None) -> Category:
        """From a validated `CategorySpec`, its metric looked up in the registry; `minimum` its
        resolved floor (ExperimentSpec.threshold_floors()) where the spec says `contact`."""
        threshold = category.threshold
        return cls(
            name=category.name,
            metric=metrics.get(category.metric),
            threshold=float(threshold.initial),
            delta=float(threshold.delta),
            event=category.event,
            minimum=minimum if threshold.minimum == "contact" else threshold.minimum,
            maximum=threshold.maximum,
            on_grid=threshold.on_grid,
        )
