"""The report's statistics (design §11): hand-computed cases, and simulations of seeds drawn from
normal distributions with known means that check the error rates the report states.

The simulations are seeded, and run the report's own functions on arrays of many reports at
once (the Welch pieces take the seeds on the last axis).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from dsmarl.experiments.claims import ClaimSample, judge_claims
from dsmarl.experiments.stats import (
    Interval,
    holm,
    probability_of_improvement,
    seeds_needed,
    t_interval,
    verdicts,
    welch_power,
    welch_test,
)

# --- t_interval -----------------------------------------------------------------------------


def test_t_interval_by_hand():
    # mean 0.7, s = 0.1, t(0.975, 2) = 4.302652729749462: 0.7 ± 4.302652729749462 · 0.1 / √3
    interval = t_interval([0.6, 0.7, 0.8])
    half = 4.302652729749462 * 0.1 / math.sqrt(3)
    assert interval.n == 3
    assert interval.mean == pytest.approx(0.7, abs=1e-15)
    assert interval.sd == pytest.approx(0.1, abs=1e-15)
    # scipy's t quantile agrees to about 1e-11 from release to release
    assert interval.low == pytest.approx(0.7 - half, abs=1e-10)
    assert interval.high == pytest.approx(0.7 + half, abs=1e-10)


def test_one_seed_has_no_interval_and_equal_seeds_a_zero_width_one():
    assert t_interval([0.42]) == Interval(0.42, None, None, None, 1)
    assert t_interval([0.0, 0.0, 0.0]) == Interval(0.0, 0.0, 0.0, 0.0, 3)


def test_higher_confidence_gives_a_wider_interval():
    values = [0.81, 0.88, 0.93, 0.79]
    narrow, wide = t_interval(values, 0.8), t_interval(values, 0.99)
    assert wide.low < narrow.low < narrow.high < wide.high


@pytest.mark.parametrize("bad", [[], [0.1, float("nan")], [float("inf")]])
def test_bad_values_are_refused(bad):
    with pytest.raises(ValueError):
        t_interval(bad)


def test_interval_round_trips_a_dict():
    for interval in (t_interval([0.1, 0.3, 0.2]), t_interval([0.5])):
        assert Interval.from_dict(interval.to_dict()) == interval


@pytest.mark.parametrize("n", [3, 5])
def test_t_interval_covers_the_true_mean_95_percent_of_the_time(n):
    """4,000 rows of n normal seeds: the 95% interval must hold the mean in 93-97% of them
    (binomial SD of the share 0.34 points; the percentile bootstrap at n = 3 gives about 75%)."""
    rng = np.random.default_rng(n)
    true_mean, sd = 0.7, 0.1
    draws = rng.normal(true_mean, sd, size=(4000, n))
    intervals = [t_interval(row) for row in draws]
    covered = np.mean([iv.low <= true_mean <= iv.high for iv in intervals])
    assert 0.93 <= covered <= 0.97, covered


# --- the Welch test -------------------------------------------------------------------------


def test_welch_test_by_hand():
    # x = 0.6, 0.7, 0.8 against y = 0.50, 0.52, 0.54, 0.56, margin 0.05:
    #   means 7/10 and 53/100, variances (ddof 1) 1/100 and 1/1500, difference 0.17;
    #   se² = (1/100)/3 + (1/1500)/4 = 7/2000;
    #   df = se⁴ / ((1/300)²/2 + (1/6000)²/3) = 1323/601 = 2.2013311148086...;
    #   t = (0.17 − 0.05) / √(7/2000) = 2.02837021134844;
    #   p = 2·(1 − F_t(2.02837021134844; 1323/601)) = 0.1679092605297;
    #   interval: 0.17 ± t(0.975; 1323/601)·√(7/2000), t(0.975; 1323/601) = 3.946702792847883.
    se = math.sqrt(7 / 2000)
    result = welch_test(np.array([0.6, 0.7, 0.8]), np.array([0.50, 0.52, 0.54, 0.56]), 0.05)
    assert float(result.difference) == pytest.approx(0.17, abs=1e-12)
    assert float(result.df) == pytest.approx(1323 / 601, abs=1e-12)
    assert float(result.statistic) == pytest.approx(0.12 / se, abs=1e-12)
    assert float(result.statistic) == pytest.approx(2.02837021134844, abs=1e-12)
    assert float(result.p_value) == pytest.approx(0.1679092605297, abs=1e-10)  # scipy's t cdf
    assert float(result.low) == pytest.approx(0.17 - 3.946702792847883 * se, abs=1e-10)
    assert float(result.high) == pytest.approx(0.17 + 3.946702792847883 * se, abs=1e-10)


def test_welch_with_one_constant_arm_has_the_other_arms_df():
    result = welch_test(np.array([0.6, 0.7, 0.8, 0.75]), np.array([0.5, 0.5, 0.5]))
    assert float(result.df) == pytest.approx(3, abs=1e-12)  # n − 1 of the varying arm
    assert math.isfinite(float(result.p_value))


def test_welch_is_undefined_without_variance_or_with_one_seed():
    for x, y in [([0.0, 0.0, 0.0], [0.5, 0.5]), ([0.3], [0.1, 0.2, 0.4])]:
        result = welch_test(np.array(x), np.array(y))
        assert math.isnan(float(result.p_value)) and math.isnan(float(result.low))
        assert float(result.difference) == pytest.approx(np.mean(x) - np.mean(y))


def test_welch_test_refuses_a_negative_margin():
    with pytest.raises(ValueError):
        welch_test(np.array([0.1, 0.2]), np.array([0.3, 0.4]), margin=-0.1)


# --- Holm -----------------------------------------------------------------------------------


def test_holm_by_hand():
    # sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1: 0.02, 0.03, 0.06, 0.04 -> running max
    adjusted, levels = holm(np.array([0.01, 0.04, 0.03, 0.005]))
    np.testing.assert_allclose(adjusted, [0.03, 0.06, 0.06, 0.02], atol=1e-15)
    np.testing.assert_allclose(levels, [0.05 / 3, 0.05 / 1, 0.05 / 2, 0.05 / 4], atol=1e-15)


def test_holm_stops_at_the_first_p_that_misses_its_level():
    # 0.04 beats its own level 0.05, but 0.03 misses 0.025 first: neither is rejected.
    adjusted, levels = holm(np.array([0.03, 0.04]))
    np.testing.assert_allclose(adjusted, [0.06, 0.06])
    np.testing.assert_allclose(levels, [0.025, 0.05])
    assert not (adjusted < 0.05).any()


def test_holm_caps_at_one_and_leaves_claims_without_a_test_out_of_the_family():
    adjusted, levels = holm(np.array([0.01, np.nan, 0.6]))
    np.testing.assert_allclose(adjusted[[0, 2]], [0.02, 0.6])
    np.testing.assert_allclose(levels[[0, 2]], [0.025, 0.05])
    assert np.isnan(adjusted[1]) and np.isnan(levels[1])
    np.testing.assert_allclose(holm(np.array([0.4, 0.5]))[0], [0.8, 0.8])
    np.testing.assert_allclose(holm(np.array([0.7, 0.9]))[0], [1.0, 1.0])


def test_holm_over_many_families_at_once_equals_one_at_a_time():
    p = np.random.default_rng(3).uniform(size=(50, 7)) ** 3
    adjusted, levels = holm(p)
    for row in range(p.shape[0]):
        one_adjusted, one_levels = holm(p[row])
        np.testing.assert_array_equal(adjusted[row], one_adjusted)
        np.testing.assert_array_equal(levels[row], one_levels)


# --- verdicts, probability of improvement ---------------------------------------------------


def test_verdicts_need_significance_and_take_the_side_of_the_margin():
    difference = np.array([0.3, 0.1, 0.3, 0.1, 0.3])
    p_adjusted = np.array([0.01, 0.01, 0.2, 0.2, np.nan])
    expected = ["holds", "contradicted", "undecided", "undecided", "undecided"]
    assert verdicts(difference, 0.2, p_adjusted).tolist() == expected


def test_probability_of_improvement_counts_ties_half():
    # pairs of (0.5, 0.7, 0.7) with (0.5, 0.6): a tie (0.5), a loss (0) and four wins: 4.5 / 6
    assert probability_of_improvement([0.5, 0.7, 0.7], [0.5, 0.6]) == pytest.approx(0.75)
    assert probability_of_improvement([0.2, 0.2], [0.2, 0.2]) == 0.5
    assert probability_of_improvement([0.1], [0.9]) == 0.0


# --- seeds needed ---------------------------------------------------------------------------


def test_seeds_needed_for_a_textbook_case():
    # Effect 1 SD, two-sided 5%, 80% power: 17 per group (the classic two-sample t-test table).
    assert seeds_needed(0.1, 0.1, 0.1, alpha=0.05) == 17
    assert welch_power(0.1, 0.1, 0.1, 17, 0.05) >= 0.8 > welch_power(0.1, 0.1, 0.1, 16, 0.05)


def test_seeds_needed_approaches_the_normal_approximation_for_small_effects():
    # n ≈ (z(1 − α/2) + z(power))² (σx² + σy²) / δ²; the t-test needs a seed or two more.
    alpha, effect, sd_x, sd_y = 0.01, 0.02, 0.1, 0.05
    z = stats.norm.ppf(1 - alpha / 2) + stats.norm.ppf(0.8)
    normal = z**2 * (sd_x**2 + sd_y**2) / effect**2
    needed = seeds_needed(effect, sd_x, sd_y, alpha)
    assert normal <= needed <= normal * 1.02 + 2


def test_seeds_needed_falls_with_the_effect_and_rises_with_a_stricter_level():
    counts = [seeds_needed(effect, 0.1, 0.05, 0.005) for effect in (0.02, 0.05, 0.1, 0.2)]
    assert counts == sorted(counts, reverse=True) and counts[0] > counts[-1]
    assert seeds_needed(0.05, 0.1, 0.05, 0.05 / 15) > seeds_needed(0.05, 0.1, 0.05, 0.05)


def test_seeds_needed_beyond_the_cap_is_none_and_a_wrong_way_effect_is_refused():
    assert seeds_needed(0.001, 0.1, 0.1, 0.05, max_seeds=1000) is None
    with pytest.raises(ValueError):
        seeds_needed(0.0, 0.1, 0.1, 0.05)


# --- a report's claims ----------------------------------------------------------------------


def test_judge_claims_on_a_hand_made_report():
    samples = [
        ClaimSample([0.90, 0.91, 0.92], [0.50, 0.52, 0.51], ">"),  # far above: holds
        ClaimSample([0.10, 0.11, 0.12], [0.50, 0.52, 0.51], ">"),  # far below: contradicted
        ClaimSample([0.60, 0.70, 0.80], [0.55, 0.65, 0.62], ">"),  # a little above: undecided
        ClaimSample([0.3], [0.1, 0.2], "<"),  # one seed: no test
    ]
    holds, contradicted, undecided, untested = judge_claims(samples)
    assert (holds.verdict, contradicted.verdict, undecided.verdict) == (
        "holds",
        "contradicted",
        "undecided",
    )
    assert untested.verdict == "undecided" and "fewer than 2 seeds" in untested.reason
    assert untested.p_value is None and untested.probability_of_improvement == 0.0
    # Holm is over the three tested claims; the smallest p is judged at 0.05 / 3.
    tested = [holds, contradicted, undecided]
    assert sorted(t.holm_level for t in tested) == pytest.approx([0.05 / 3, 0.05 / 2, 0.05])
    assert undecided.holm_level == 0.05  # the largest p of three
    right = np.array([0.55, 0.65, 0.62])
    expected = seeds_needed(0.7 - right.mean(), 0.1, right.std(ddof=1), alpha=0.05)
    assert undecided.seeds_needed == expected == 13
    assert holds.seeds_needed is None and holds.probability_of_improvement == 1.0
    assert holds.difference == pytest.approx(0.4)
    assert contradicted.difference == pytest.approx(-0.4)


def test_a_claim_the_data_point_away_from_has_no_seed_count():
    (test,) = judge_claims([ClaimSample([0.50, 0.60, 0.55], [0.52, 0.62, 0.60], ">")])
    assert test.verdict == "undecided" and test.seeds_needed is None
    assert "not beyond the margin" in test.seeds_needed_note


def test_equal_seeds_in_both_arms_give_an_undecided_claim_that_says_why():
    (test,) = judge_claims([ClaimSample([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], "<")])
    assert test.verdict == "undecided" and "no variance" in test.reason
    assert test.probability_of_improvement == 0.5 and test.difference == 0.0


def test_less_than_is_greater_than_mirrored():
    rng = np.random.default_rng(1)
    for _ in range(20):
        a, b = rng.normal(0.5, 0.1, 3), rng.normal(0.6, 0.1, 4)
        margin = float(rng.uniform(0, 0.1))
        (greater,) = judge_claims([ClaimSample(a, b, ">", margin)])
        (less,) = judge_claims([ClaimSample(b, a, "<", margin)])
        assert greater == less


def test_judge_claims_agrees_with_the_vectorized_pieces():
    """The simulations below run welch_test, holm and verdicts on arrays; judge_claims runs them
    claim by claim. Both give the same p-values and verdicts."""
    rng = np.random.default_rng(7)
    x, y = rng.normal(0.5, 0.1, (20, 6, 3)), rng.normal(0.55, 0.1, (20, 6, 3))
    result = welch_test(x, y)
    adjusted, _ = holm(result.p_value)
    expected = verdicts(result.difference, 0.0, adjusted)
    for report in range(x.shape[0]):
        judged = judge_claims([ClaimSample(x[report, c], y[report, c], ">") for c in range(6)])
        np.testing.assert_allclose([t.p_adjusted for t in judged], adjusted[report], rtol=1e-12)
        assert [t.verdict for t in judged] == expected[report].tolist()


# --- error rates ----------------------------------------------------------------------------

REPORTS = 20_000  # SD of an estimated 5% rate: √(0.05·0.95/20,000) = 0.0015
BOUND = 0.05 + 3 * math.sqrt(0.05 * 0.95 / REPORTS)  # 5.46%: exceeded by chance with p ≈ 0.001


def _familywise_rate(n: int, sd_ratio: float, seed: int) -> float:
    """The share of simulated reports of 15 true-null claims with any verdict but undecided:
    equal means, or (every other claim, "far above by 0.1") a difference exactly at the margin;
    SDs differ between claims, and within a claim by `sd_ratio`."""
    rng = np.random.default_rng(seed)
    claims = 15
    margin = np.where(np.arange(claims) % 2 == 0, 0.0, 0.1)
    sd = rng.uniform(0.02, 0.15, size=(REPORTS, claims, 1))
    x = 0.5 + margin[:, None] + rng.standard_normal((REPORTS, claims, n)) * sd * sd_ratio
    y = 0.5 + rng.standard_normal((REPORTS, claims, n)) * sd
    result = welch_test(x, y, margin)
    adjusted, _ = holm(result.p_value)
    decided = verdicts(result.difference, margin, adjusted) != "undecided"
    return float(decided.any(axis=-1).mean())


@pytest.mark.parametrize("n", [3, 5])
def test_familywise_error_of_a_report_is_at_most_five_percent(n):
    """15 claims whose null is true (SDs alike in both arms, different between claims): the
    share of reports with any "holds" or "contradicted" stays under 5% + 3 simulation SDs."""
    rate = _familywise_rate(n, sd_ratio=1.0, seed=n)
    assert rate <= BOUND, rate


def test_familywise_error_with_unequal_sds_is_the_documented_excess():
    """Welch's test is approximate: at 3 seeds with one arm's SD 4 times the other's it rejects
    more often than its level, and a report's familywise rate reaches about 7.5% (design §11)."""
    rate = _familywise_rate(3, sd_ratio=4.0, seed=11)
    assert 0.06 < rate < 0.09, rate


def test_a_real_difference_is_found():
    """The other side of the coin: 5 seeds per arm and a difference of 4 SDs hold nearly always,
    and the same difference against the claim is contradicted nearly always."""
    rng = np.random.default_rng(5)
    x, y = rng.normal(0.4, 0.1, (2000, 15, 5)), rng.normal(0.0, 0.1, (2000, 15, 5))
    for left, right, verdict in ((x, y, "holds"), (y, x, "contradicted")):
        result = welch_test(left, right)
        adjusted, _ = holm(result.p_value)
        assert np.mean(verdicts(result.difference, 0.0, adjusted) == verdict) > 0.95
