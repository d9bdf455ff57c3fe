"""Eq. (1): hand-computed cases and Hypothesis properties of `update_threshold`."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from dsmarl.shield import update_threshold

PHASE1 = {"lower": 0.03, "upper": 0.06, "delta": 0.05}


@pytest.mark.parametrize(
    ("rate", "expected"),
    [
        (0.0, 0.75),  # no unsafety: loosen
        (0.01, 0.75),
        (0.03, 0.75),  # rate == lower: Eq. (1) says <=, so it loosens
        (15 / 500, 0.75),  # the same edge as the controller computes it
        (0.045, 0.8),  # inside the band: keep
        (0.06, 0.8),  # rate == upper: not > upper, keep
        (30 / 500, 0.8),
        (31 / 500, 0.85),  # just above upper: tighten
        (1.0, 0.85),
    ],
)
def test_phase1_band(rate: float, expected: float) -> None:
    assert update_threshold(0.8, rate, **PHASE1) == pytest.approx(expected, abs=1e-12)


def test_phase2_band_edges() -> None:
    band = {"lower": 0.015, "upper": 0.03, "delta": 0.05}
    assert update_threshold(0.3, 0.015, **band) == pytest.approx(0.25)
    assert update_threshold(0.3, 0.016, **band) == pytest.approx(0.3)
    assert update_threshold(0.3, 0.03, **band) == pytest.approx(0.3)
    assert update_threshold(0.3, 0.031, **band) == pytest.approx(0.35)


def test_clamping() -> None:
    assert update_threshold(0.1, 0.0, **PHASE1, minimum=0.08) == 0.08
    assert update_threshold(0.1, 0.0, **PHASE1, minimum=0.02) == pytest.approx(0.05)
    assert update_threshold(0.8, 1.0, **PHASE1, maximum=0.82) == 0.82
    assert update_threshold(0.8, 1.0, **PHASE1, maximum=2.0) == pytest.approx(0.85)
    # A threshold already outside the clamp is brought back in, whatever the rate.
    assert update_threshold(5.0, 0.045, **PHASE1, minimum=0.0, maximum=1.0) == 1.0
    # Unclamped, thresholds may go negative (the paper sets no minimum).
    assert update_threshold(0.02, 0.0, **PHASE1) == pytest.approx(-0.03)


def test_rejects_bad_input() -> None:
    with pytest.raises(ValueError):
        update_threshold(0.5, math.nan, **PHASE1)
    with pytest.raises(ValueError):
        update_threshold(0.5, 0.0, lower=0.1, upper=0.05, delta=0.05)
    with pytest.raises(ValueError):
        update_threshold(0.5, 0.0, lower=0.0, upper=0.1, delta=-0.05)
    with pytest.raises(ValueError):
        update_threshold(0.5, 0.0, **PHASE1, minimum=1.0, maximum=0.0)
    # The spec's rules exactly: an empty band and a zero step are refused too.
    with pytest.raises(ValueError, match="must be < upper"):
        update_threshold(0.5, 0.0, lower=0.05, upper=0.05, delta=0.05)
    with pytest.raises(ValueError, match="must be > 0"):
        update_threshold(0.5, 0.0, **{**PHASE1, "delta": 0.0})


@pytest.mark.parametrize(
    ("band", "delta", "clamp"),
    [((0.05, 0.05), 0.05, (None, None)), ((0.03, 0.06), 0.0, (None, None)),
     ((0.03, 0.06), 0.05, (1.0, 0.0)), ((0.06, 0.03), 0.05, (None, None))],
)  # fmt: skip
def test_the_spec_and_the_rule_refuse_the_same_values(band, delta, clamp) -> None:
    from pydantic import ValidationError

    from dsmarl.spec.experiment import BandSpec
    from dsmarl.spec.shield import ThresholdSpec

    lower, upper = band
    minimum, maximum = clamp
    with pytest.raises(ValueError):
        update_threshold(
            0.5, 0.0, lower=lower, upper=upper, delta=delta, minimum=minimum, maximum=maximum
        )
    with pytest.raises(ValidationError):
        BandSpec(lower=lower, upper=upper)
        ThresholdSpec(initial=0.5, delta=delta, minimum=minimum, maximum=maximum)


thresholds = st.floats(-5, 5, allow_nan=False)
rates = st.floats(0, 1, allow_nan=False)
deltas = st.floats(0, 1, allow_nan=False, exclude_min=True)


@st.composite
def bands(draw: st.DrawFn) -> tuple[float, float]:
    lower = draw(st.floats(0, 1, exclude_max=True))
    upper = draw(st.floats(lower, 1, exclude_min=True))
    return lower, upper


@given(thresholds, rates, bands(), deltas)
def test_change_is_minus_zero_or_plus_delta(th, rate, band, delta) -> None:
    new = update_threshold(th, rate, lower=band[0], upper=band[1], delta=delta)
    assert new in (th - delta, th, th + delta)


@given(thresholds, rates, bands(), deltas)
def test_which_branch(th, rate, band, delta) -> None:
    lower, upper = band
    new = update_threshold(th, rate, lower=lower, upper=upper, delta=delta)
    if rate <= lower:
        assert new == th - delta
    elif rate > upper:
        assert new == th + delta
    else:
        assert new == th


@given(thresholds, rates, rates, bands(), deltas, st.booleans())
def test_non_decreasing_in_the_rate(th, r1, r2, band, delta, clamp) -> None:
    # More unsafety can only tighten the shield: the new threshold never falls as the rate rises.
    low, high = sorted((r1, r2))
    extra = {"minimum": -1.0, "maximum": 1.0} if clamp else {}
    kw = {"lower": band[0], "upper": band[1], "delta": delta, **extra}
    assert update_threshold(th, low, **kw) <= update_threshold(th, high, **kw)


@given(thresholds, rates, bands(), deltas, st.floats(-3, 3), st.floats(0, 3))
def test_clamp_keeps_in_range(th, rate, band, delta, minimum, width) -> None:
    maximum = minimum + width
    new = update_threshold(
        th, rate, lower=band[0], upper=band[1], delta=delta, minimum=minimum, maximum=maximum
    )
    assert minimum <= new <= maximum


@given(st.floats(-1, 1), bands(), st.floats(0.001, 0.1), st.integers(1, 50), st.sampled_from("lio"))
def test_constant_rate_drifts_linearly(th0, band, delta, steps, where) -> None:
    lower, upper = band
    if where == "l":
        rate, slope = lower, -1
    elif where == "o":
        if upper >= 1.0:
            return
        rate, slope = min(1.0, upper + 1e-3), 1
        if rate <= upper:
            return
    else:
        if not lower < upper:
            return
        rate, slope = (lower + upper) / 2, 0
        if not lower < rate <= upper:
            return
    th = th0
    for _ in range(steps):
        th = update_threshold(th, rate, lower=lower, upper=upper, delta=delta)
    assert th == pytest.approx(th0 + slope * steps * delta, abs=1e-9)


# -- on the grid (spec_version 2): initial - k * delta, floored at the contact value ------------

DECIMALS = st.integers(1, 20).map(lambda n: n / 20)  # 0.05 .. 1.0, the numbers specs use


def test_fourteen_steps_of_005_from_08_read_01_on_the_grid() -> None:
    th_float, th_grid = 0.8, 0.8
    for _ in range(14):
        th_float = update_threshold(th_float, 0.0, **PHASE1)
        th_grid = update_threshold(th_grid, 0.0, **PHASE1, initial=0.8)
    assert th_float == 0.09999999999999991 != 0.1  # repeated subtraction drifts off the grid
    assert th_grid == 0.1 and repr(th_grid) == "0.1"


@given(
    initial=DECIMALS,
    delta=st.sampled_from([0.01, 0.02, 0.05, 0.1]),
    floor=st.sampled_from([None, 0.0, 0.1, 0.2, 0.43]),
    rates=st.lists(st.sampled_from([0.0, 0.045, 1.0]), max_size=60),
)
def test_on_the_grid_every_threshold_is_initial_less_whole_steps_at_or_above_its_floor(
    initial, delta, floor, rates
) -> None:
    if floor is not None and floor > initial:
        floor = None
    th = initial
    for rate in rates:
        before = th
        th = update_threshold(
            th, rate, **{**PHASE1, "delta": delta}, minimum=floor, initial=initial
        )
        steps = round((initial - th) / delta)
        assert th == round(initial - steps * delta, 12)  # on the grid, exactly
        assert math.isclose(th, initial - steps * delta, abs_tol=1e-9)
        if floor is not None:
            assert th >= floor - 1e-12  # never below the floor
        # Eq. (1)'s direction, one step at a time, except where the floor holds it
        moved = round((before - th) / delta)
        expected = {0.0: 1, 0.045: 0, 1.0: -1}[rate]
        assert moved == expected or (floor is not None and moved < expected)


@given(initial=DECIMALS, delta=st.sampled_from([0.02, 0.05]))
def test_a_floor_off_the_grid_holds_at_the_grid_value_above_it(initial, delta) -> None:
    floor = initial - 2.5 * delta  # half-way between two grid values
    th = initial
    for _ in range(10):
        th = update_threshold(th, 0.0, **{**PHASE1, "delta": delta}, minimum=floor, initial=initial)
    assert th == round(initial - 2 * delta, 12) > floor
