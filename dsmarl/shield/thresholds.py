"""The threshold update rule (paper Eq. (1)) and the controller that applies it per window.

    th_m - delta   if N_unsafe_m / N <= lower
    th_m + delta   if N_unsafe_m / N >  upper
    th_m           otherwise

then clamped to [minimum, maximum] where they are set (design §4, the thresholds). On a grid
(`initial` given) the result is the nearest value initial - k * delta, k an integer, rounded to
12 decimals (0.8 - 14 * 0.05 reads 0.1, not 0.09999999999999991), and the clamps are the grid's
values nearest inside [minimum, maximum]. A higher unsafety rate can only raise the threshold
(tighten the shield), so the result is non-decreasing in the rate.

`ThresholdController` keeps, per category, the current threshold. Its one windowing API,
`record`, counts the real unsafeties (collisions, not threshold judgements) of finished episodes
fed in the order they finished, in batches of any size, cut at window ends by the controller's
own clock (dsmarl.core.window_clock), so each episode counts toward the window it finished in,
and applies Eq. (1) at every window end with the band in force for the episode that closes the
window. The trainer feeds it the pieces its own window clock cuts (so both close together) and
`ShieldedParallelEnv` each finished episode.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dsmarl.core.rules import check_band, check_clamp, check_delta, check_window, duplicate_name
from dsmarl.core.window_clock import WindowClock


def update_threshold(
    th: float,
    unsafe_rate: float,
    *,
    lower: float,
    upper: float,
    delta: float,
    minimum: float | None = None,
    maximum: float | None = None,
    initial: float | None = None,
) -> float:
    """One application of Eq. (1) to threshold `th` given the window's unsafety rate; with
    `initial`, on the grid initial - k * delta."""
    if math.isnan(unsafe_rate):
        raise ValueError("unsafe_rate is NaN")
    # The spec's rules (dsmarl.core.rules), so the shield accepts exactly what a spec may hold.
    check_band(lower, upper)
    check_delta(delta)
    check_clamp(minimum, maximum)
    if unsafe_rate <= lower:
        new = th - delta
    elif unsafe_rate > upper:
        new = th + delta
    else:
        new = th
    if initial is not None:
        return _on_grid(new, initial=initial, delta=delta, minimum=minimum, maximum=maximum)
    if minimum is not None and new < minimum:
        new = minimum
    if maximum is not None and new > maximum:
        new = maximum
    return float(new)


GRID_DECIMALS = 12  # far below any delta a spec uses, far above float64's noise at O(1) values


def grid_value(initial: float, steps: int, delta: float) -> float:
    """initial - steps * delta, rounded so that a grid of decimal numbers reads as decimals."""
    return round(initial - steps * delta, GRID_DECIMALS)


def _on_grid(
    value: float, *, initial: float, delta: float, minimum: float | None, maximum: float | None
) -> float:
    """The grid value nearest `value`, moved inside [minimum, maximum] by whole steps."""
    steps = round((initial - value) / delta)
    if minimum is not None:  # the lowest grid value at or above minimum: the most steps down
        steps = min(steps, math.floor((initial - minimum) / delta + 1e-9))
    if maximum is not None:  # the highest at or below maximum
        steps = max(steps, math.ceil((initial - maximum) / delta - 1e-9))
    return grid_value(initial, steps, delta)


def conservative_thresholds(after_each_window: Sequence[np.ndarray], windows: int) -> np.ndarray:
    """Each category's largest threshold over the last `windows` windows (the strictest shield).

    With delta 0.05 and a narrow band, Eq. (1) often alternates between two neighbouring values
    from window to window; the last window's value is then a coin toss between a loose and a
    strict final shield, and this takes the strict one.
    """
    if windows < 1:
        raise ValueError(f"windows ({windows}) must be >= 1")
    recent = np.asarray(after_each_window[-windows:], dtype=np.float64)
    return recent.max(axis=0)


@dataclass(frozen=True)
class WindowUpdate:
    """What happened when a window of N finished episodes closed."""

    episode: int  # finished episodes counted so far, including this window
    rates: np.ndarray  # (C,) N_unsafe_m / N over the window
    thresholds_before: np.ndarray  # (C,)
    thresholds: np.ndarray  # (C,) after the update
    lower: float | None  # the band applied (None: counted only, thresholds kept)
    upper: float | None


def _per_category(value: Any, count: int, name: str) -> list[float | None]:
    if value is None or np.isscalar(value):
        return [None if value is None else float(value)] * count
    values = list(value)
    if len(values) != count:
        raise ValueError(f"{name}: expected {count} values (one per category), got {len(values)}")
    return [None if v is None else float(v) for v in values]


def _band_at(value: float | np.ndarray | None, index: int) -> float | None:
    if value is None:
        return None
    array = np.asarray(value, dtype=np.float64)
    return float(array) if array.ndim == 0 else float(array[index])


class ThresholdController:
    """Per-category thresholds th_m updated by Eq. (1) after every `window` finished episodes.

    `initial`, `delta`, `minimum`, `maximum` are scalars (shared) or one value per category.
    """

    def __init__(
        self,
        names: Sequence[str],
        initial: float | Sequence[float],
        delta: float | Sequence[float],
        window: int,
        minimum: float | Sequence[float | None] | None = None,
        maximum: float | Sequence[float | None] | None = None,
        on_grid: bool | Sequence[bool] = False,
    ) -> None:
        self.names = tuple(names)
        twice = duplicate_name(self.names)
        if twice is not None:
            raise ValueError(f"category name {twice!r} is used twice; names must be unique")
        check_window(window)
        count = len(self.names)
        self.window = int(window)
        self.delta = [float(d) for d in _per_category(delta, count, "delta")]  # type: ignore[arg-type]
        self.minimum = _per_category(minimum, count, "minimum")
        self.maximum = _per_category(maximum, count, "maximum")
        for step, low, high in zip(self.delta, self.minimum, self.maximum, strict=True):
            check_delta(step)
            check_clamp(low, high)
        start = _per_category(initial, count, "initial")
        grids = [bool(on_grid)] * count if isinstance(on_grid, bool) else list(on_grid)
        if len(grids) != count:
            raise ValueError(f"on_grid: expected {count} values (one per category)")
        # the grid's origin per category (None: steps in floating point)
        self.grid_origin = [s if g else None for s, g in zip(start, grids, strict=True)]
        self._thresholds = np.array(start, dtype=np.float64)
        self._counts = np.zeros(count, dtype=np.int64)  # record's unsafeties in the open window
        self._clock = WindowClock(self.window)  # record's window ends
        self.episodes = 0  # finished episodes counted in total
        self.updates: list[WindowUpdate] = []

    @classmethod
    def from_spec(
        cls, shield_spec: Any, floors: Sequence[float | None] | None = None
    ) -> ThresholdController:
        """From a validated `ShieldSpec` (its window is already scaled by --episodes-scale);
        `floors`: each category's resolved minimum (ExperimentSpec.threshold_floors(), which
        reads `minimum: contact` from the metric)."""
        categories = shield_spec.categories
        if floors is None:
            floors = [c.threshold.minimum for c in categories]
        if "contact" in floors:
            raise ValueError("minimum 'contact' needs the task: pass the resolved floors")
        return cls(
            names=[c.name for c in categories],
            initial=[c.threshold.initial for c in categories],
            delta=[c.threshold.delta for c in categories],
            window=shield_spec.window,
            minimum=list(floors),
            maximum=[c.threshold.maximum for c in categories],
            on_grid=[c.threshold.on_grid for c in categories],
        )

    @property
    def thresholds(self) -> np.ndarray:
        """Current thresholds, (C,), in category order (a copy)."""
        return self._thresholds.copy()

    @property
    def history(self) -> list[tuple[int, np.ndarray]]:
        """(finished episodes, thresholds) at the start and after every window, for plots."""
        start = self.updates[0].thresholds_before if self.updates else self._thresholds
        return [(0, start.copy())] + [(u.episode, u.thresholds.copy()) for u in self.updates]

    @property
    def rate_history(self) -> list[tuple[int, np.ndarray]]:
        """(finished episodes, per-category unsafety rate of the window that closed there)."""
        return [(u.episode, u.rates.copy()) for u in self.updates]

    @property
    def pending(self) -> int:
        """Finished episodes `record` holds in the open (not yet closed) window."""
        return self._clock.filled

    def record(
        self,
        finished_unsafe: np.ndarray,
        lower: float | np.ndarray | None = None,
        upper: float | np.ndarray | None = None,
        *,
        band_of: Callable[[int], Any] | None = None,
    ) -> list[WindowUpdate]:
        """Count finished episodes, in finishing order, and update at every window end.

        finished_unsafe: (E, C) bool, row e = episode e had a real unsafety of category c.
        lower, upper: the band of the phase in force, a scalar for the whole batch or an (E,)
            array giving each episode's band (a window uses the band of the episode closing it).
            None: count and log rates but keep the thresholds (e.g. a phase without a shield).
        band_of: instead of lower and upper, a function of the 0-based number of the episode
            closing a window that returns its band (with .lower and .upper) or None.
        Returns the windows closed by this batch, oldest first (also appended to `updates`).
        """
        if band_of is not None and (lower is not None or upper is not None):
            raise ValueError("give lower and upper, or band_of, not both")
        flags = np.asarray(finished_unsafe, dtype=bool)
        if flags.ndim == 1 and len(self.names) == 1:
            flags = flags[:, None]
        if flags.ndim != 2 or flags.shape[1] != len(self.names):
            raise ValueError(
                f"finished_unsafe must have shape (episodes, {len(self.names)}), got {flags.shape}"
            )
        if (lower is None) != (upper is None):
            raise ValueError("give both band edges or neither")
        closed: list[WindowUpdate] = []
        for piece in self._clock.cut(flags.shape[0]):
            self._counts += flags[piece.slice].sum(axis=0)
            self.episodes = piece.episodes
            if piece.closes:
                if band_of is not None:
                    band = band_of(piece.episodes - 1)
                    edges = (None, None) if band is None else (band.lower, band.upper)
                else:
                    edges = (_band_at(lower, piece.stop - 1), _band_at(upper, piece.stop - 1))
                closed.append(self._close_window(self._counts / self.window, *edges))
                self._counts[:] = 0
        return closed

    def resume_window(self, open_window_unsafe: np.ndarray) -> None:
        """Take the open window's episodes so far (E, C) as counted, the thresholds and the
        episode count as they are: for a checkpoint whose controller kept no window of its own."""
        flags = np.asarray(open_window_unsafe, dtype=bool).reshape(-1, len(self.names))
        self._counts = flags.sum(axis=0).astype(np.int64)
        self.episodes += flags.shape[0]
        self._clock.load_state_dict(
            {"window": self.window, "filled": flags.shape[0], "episodes": self.episodes}
        )

    def _close_window(self, rates: np.ndarray, lower: float | None, upper: float | None):
        """Eq. (1) for each category at the close of a window with these unsafety rates (C,);
        lower, upper None: keep the thresholds, log the rates."""
        rates = np.asarray(rates, dtype=np.float64)
        before = self._thresholds.copy()
        if lower is not None and upper is not None:
            for c in range(len(self.names)):
                self._thresholds[c] = update_threshold(
                    float(before[c]),
                    float(rates[c]),
                    lower=lower,
                    upper=upper,
                    delta=self.delta[c],
                    minimum=self.minimum[c],
                    maximum=self.maximum[c],
                    initial=self.grid_origin[c],
                )
        update = WindowUpdate(
            self.episodes, rates.copy(), before, self._thresholds.copy(), lower, upper
        )
        self.updates.append(update)
        return update

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume exactly, as plain Python data (JSON-serialisable)."""
        return {
            "names": list(self.names),
            "window": self.window,
            "delta": list(self.delta),
            "minimum": list(self.minimum),
            "maximum": list(self.maximum),
            "grid_origin": list(self.grid_origin),
            "thresholds": [float(t) for t in self._thresholds],
            "counts": [int(c) for c in self._counts],
            "filled": self._clock.filled,
            "episodes": self.episodes,
            "updates": [
                {
                    "episode": u.episode,
                    "rates": [float(r) for r in u.rates],
                    "thresholds_before": [float(t) for t in u.thresholds_before],
                    "thresholds": [float(t) for t in u.thresholds],
                    "lower": u.lower,
                    "upper": u.upper,
                }
                for u in self.updates
            ],
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a `state_dict()`; the categories must be the same, in the same order."""
        if tuple(state["names"]) != self.names:
            raise ValueError(
                f"checkpoint categories {tuple(state['names'])} differ from {self.names}"
            )
        self.window = int(state["window"])
        self.delta = [float(d) for d in state["delta"]]
        self.minimum = [None if v is None else float(v) for v in state["minimum"]]
        self.maximum = [None if v is None else float(v) for v in state["maximum"]]
        origins = state.get("grid_origin", [None] * len(self.names))  # older checkpoints: none
        self.grid_origin = [None if v is None else float(v) for v in origins]
        self._thresholds = np.array(state["thresholds"], dtype=np.float64)
        self._counts = np.array(state["counts"], dtype=np.int64)
        self.episodes = int(state["episodes"])
        self._clock = WindowClock(self.window)
        self._clock.load_state_dict(
            {"window": self.window, "filled": state["filled"], "episodes": self.episodes}
        )
        self.updates = [
            WindowUpdate(
                int(u["episode"]),
                np.array(u["rates"], dtype=np.float64),
                np.array(u["thresholds_before"], dtype=np.float64),
                np.array(u["thresholds"], dtype=np.float64),
                u["lower"],
                u["upper"],
            )
            for u in state["updates"]
        ]
