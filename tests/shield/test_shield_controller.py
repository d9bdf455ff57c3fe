"""ThresholdController: windows, batches straddling window ends, checkpoints, a closed loop."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dsmarl.shield import ThresholdController
from dsmarl.spec import ShieldSpec


def make(window: int = 4, **kw) -> ThresholdController:
    options = {"initial": [0.8, 0.5], "delta": 0.05, "window": window, **kw}
    return ThresholdController(["col", "cross"], **options)


def flags(*rows: tuple[int, int]) -> np.ndarray:
    return np.array(rows, dtype=bool).reshape(-1, 2)


def test_from_spec_defaults() -> None:
    controller = ThresholdController.from_spec(ShieldSpec(), floors=[0.1, 0.2])
    assert controller.names == ("col", "cross")
    np.testing.assert_array_equal(controller.thresholds, [0.8, 0.5])
    assert controller.window == 500
    assert controller.minimum == [0.1, 0.2] and controller.grid_origin == [0.8, 0.5]


def test_from_spec_needs_the_floors_that_contact_names() -> None:
    with pytest.raises(ValueError, match="contact"):
        ThresholdController.from_spec(ShieldSpec())


def test_no_update_before_the_window_is_full() -> None:
    controller = make()
    assert controller.record(flags((1, 0), (0, 0), (0, 0)), 0.03, 0.06) == []
    np.testing.assert_array_equal(controller.thresholds, [0.8, 0.5])
    assert controller.pending == 3 and controller.episodes == 3


def test_batch_straddling_a_window_end() -> None:
    # Window 4: three episodes already in; the next batch of three closes the window with its
    # first episode, and its other two open the next window.
    controller = make(window=4)
    controller.record(flags((0, 0), (0, 0), (0, 0)), 0.0, 0.5)
    closed = controller.record(flags((1, 1), (1, 0), (1, 0)), 0.0, 0.5)
    assert len(closed) == 1
    np.testing.assert_allclose(closed[0].rates, [0.25, 0.25])  # only the first one counted
    assert closed[0].episode == 4
    assert controller.pending == 2
    closed = controller.record(flags((0, 0), (0, 0)), 0.0, 0.5)
    np.testing.assert_allclose(closed[0].rates, [0.5, 0.0])  # the two carried over
    assert controller.episodes == 8


def test_one_batch_closing_several_windows() -> None:
    controller = make(window=2)
    closed = controller.record(flags((1, 0), (1, 0), (0, 0), (0, 0), (0, 1)), 0.0, 0.5)
    assert [u.episode for u in closed] == [2, 4]
    np.testing.assert_allclose(closed[0].rates, [1.0, 0.0])
    # window 1: col rate 1 > 0.5 raises, cross rate 0 <= 0 lowers; window 2: both lower.
    np.testing.assert_allclose(closed[0].thresholds, [0.85, 0.45])
    np.testing.assert_allclose(closed[1].thresholds, [0.80, 0.40])
    assert controller.pending == 1


def test_paper_band_edges_through_the_controller() -> None:
    # N = 500: 15 unsafe (rate == lower 0.03) loosens, 30 (== upper 0.06) keeps, 31 tightens.
    for unsafe, expected in ((15, 0.75), (16, 0.8), (30, 0.8), (31, 0.85)):
        controller = ThresholdController(["col"], initial=0.8, delta=0.05, window=500)
        batch = np.zeros((500, 1), dtype=bool)
        batch[:unsafe] = True
        controller.record(batch, 0.03, 0.06)
        assert controller.thresholds[0] == pytest.approx(expected), unsafe


def test_per_episode_band_uses_the_closing_episode() -> None:
    controller = make(window=2)
    # Episode 2 closes the window under the second band (lower 0.6): rate 0.5 <= 0.6 lowers.
    closed = controller.record(flags((1, 1), (0, 0)), np.array([0.0, 0.6]), np.array([0.1, 0.9]))
    np.testing.assert_allclose(closed[0].thresholds, [0.75, 0.45])
    assert (closed[0].lower, closed[0].upper) == (0.6, 0.9)


def test_no_band_counts_but_keeps_thresholds() -> None:
    controller = make(window=2)
    closed = controller.record(flags((1, 0), (1, 0)), None, None)
    np.testing.assert_allclose(closed[0].rates, [1.0, 0.0])
    np.testing.assert_array_equal(controller.thresholds, [0.8, 0.5])


def test_clamps_per_category_and_history() -> None:
    controller = make(window=1, minimum=[0.7, None], maximum=[None, 0.55])
    controller.record(flags((0, 1), (0, 1), (0, 1)), 0.0, 0.5)
    np.testing.assert_allclose(controller.thresholds, [0.7, 0.55])
    history = controller.history
    assert [e for e, _ in history] == [0, 1, 2, 3]
    np.testing.assert_allclose(history[0][1], [0.8, 0.5])
    np.testing.assert_allclose(history[1][1], [0.75, 0.55])
    assert [e for e, _ in controller.rate_history] == [1, 2, 3]


def test_rejects_bad_shapes() -> None:
    controller = make()
    with pytest.raises(ValueError):
        controller.record(np.zeros((3, 3), dtype=bool), 0.0, 0.1)
    with pytest.raises(ValueError):
        controller.record(np.zeros((3, 2), dtype=bool), 0.0, None)
    with pytest.raises(ValueError):
        ThresholdController(["a", "a"], initial=0.1, delta=0.1, window=1)


episode_flags = st.lists(st.tuples(st.booleans(), st.booleans()), min_size=0, max_size=40)


def _split(rows: list, cuts: list[int]) -> list[np.ndarray]:
    points = sorted({min(c, len(rows)) for c in cuts})
    pieces, start = [], 0
    for p in [*points, len(rows)]:
        pieces.append(flags(*rows[start:p]) if p > start else np.zeros((0, 2), dtype=bool))
        start = p
    return pieces


@settings(max_examples=60, deadline=None)
@given(episode_flags, st.lists(st.integers(0, 40), max_size=6), st.integers(1, 7))
def test_batching_does_not_matter(rows, cuts, window) -> None:
    whole, pieces = make(window), make(window)
    whole.record(flags(*rows) if rows else np.zeros((0, 2), bool), 0.2, 0.4)
    for piece in _split(rows, cuts):
        pieces.record(piece, 0.2, 0.4)
    assert whole.state_dict() == pieces.state_dict()
    assert len(whole.updates) == len(rows) // window


@settings(max_examples=40, deadline=None)
@given(episode_flags, episode_flags, st.integers(1, 7))
def test_checkpoint_restores_exactly(first, second, window) -> None:
    original = make(window, minimum=0.0)
    original.record(flags(*first) if first else np.zeros((0, 2), bool), 0.2, 0.4)
    saved = json.loads(json.dumps(original.state_dict()))  # plain data survives JSON
    restored = make(window, minimum=0.0)
    restored.load_state_dict(saved)
    assert restored.state_dict() == original.state_dict()
    rest = flags(*second) if second else np.zeros((0, 2), bool)
    original.record(rest, 0.2, 0.4)
    restored.record(rest, 0.2, 0.4)
    assert restored.state_dict() == original.state_dict()
    np.testing.assert_array_equal(restored.thresholds, original.thresholds)


def test_load_rejects_other_categories() -> None:
    with pytest.raises(ValueError):
        ThresholdController(["x"], initial=0.1, delta=0.1, window=1).load_state_dict(
            make().state_dict()
        )


@settings(max_examples=30, deadline=None)
@given(
    st.floats(0.0, 1.5),  # where the plant's unsafety rate crosses 0.5
    st.floats(0.5, 4.0),  # how steeply it falls as the threshold rises
    st.sampled_from([(0.03, 0.06), (0.015, 0.03), (0.1, 0.3)]),
    st.floats(-0.5, 2.0),  # initial threshold
    st.sampled_from([0.02, 0.05]),
    st.lists(st.integers(3, 60), min_size=1, max_size=5),  # batch sizes of finished episodes
)
def test_closed_loop_settles_around_the_band(knee, slope, band, th0, delta, batch_sizes) -> None:
    # A simulated plant: the lower the threshold, the more real unsafety. Eq. (1) must then keep
    # th in the band's preimage [t_lo, t_hi] widened by one delta each side, oscillating (or
    # resting) there and never drifting off.
    window = 100
    lower, upper = band

    def count(th):
        return np.round(np.clip(0.5 - slope * (th - knee), 0.0, 1.0) * window)

    step = 1e-3
    grid = np.arange(-3.0, 5.0, step)
    rates = count(grid) / window
    t_lo = grid[rates > upper].max()  # below it the plant is too unsafe: th rises
    t_hi = grid[rates <= lower].min()  # at or above it the plant is safe enough: th falls
    controller = ThresholdController(["m"], initial=th0, delta=delta, window=window)
    sizes = itertools.cycle(batch_sizes)
    for _ in range(300):
        # The threshold is constant within a window; its episodes see the plant's rate there.
        episodes = np.arange(window) < count(controller.thresholds[0])
        start = 0
        while start < window:
            size = min(next(sizes), window - start)
            controller.record(episodes[start : start + size, None], lower, upper)
            start += size
    assert len(controller.updates) == 300
    settled = np.array([t[0] for _, t in controller.history[-100:]])
    slack = step + 1e-9
    assert settled.min() >= t_lo - delta - slack
    assert settled.max() <= t_hi + delta + slack
    assert settled.max() - settled.min() <= (t_hi - t_lo) + 2 * delta + 2 * slack
