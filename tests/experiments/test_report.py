"""The report: bootstrap intervals, claim verdicts, the paper's Table I, collect() and its files."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from dsmarl.experiments.recipe import COLUMNS, load_recipe
from dsmarl.experiments.report import (
    CSV_COLUMNS,
    EXTRA_COLUMNS,
    Report,
    collect,
    load_report,
    render_report,
    write_report,
)
from dsmarl.experiments.stats import Interval, bootstrap_ci, claim_verdict
from dsmarl.spec import load_spec
from dsmarl.training import train

ROOT = Path(__file__).resolve().parents[2]
TABLE1 = ROOT / "reproduce" / "table1.yaml"
TINY = ROOT / "tests" / "training" / "tiny-ds.yaml"

# --- bootstrap_ci ---------------------------------------------------------------------------


def test_one_value_gives_a_degenerate_interval():
    assert bootstrap_ci([0.42]) == Interval(0.42, 0.42, 0.42)


def test_equal_values_give_a_degenerate_interval():
    assert bootstrap_ci([0.0, 0.0, 0.0]) == Interval(0.0, 0.0, 0.0)
    assert bootstrap_ci([0.3] * 5) == Interval(0.3, 0.3, 0.3)


def test_interval_contains_the_mean_and_stays_within_the_data():
    values = [0.81, 0.88, 0.93]
    interval = bootstrap_ci(values)
    assert interval.mean == pytest.approx(np.mean(values))
    assert min(values) <= interval.low <= interval.mean <= interval.high <= max(values)


def test_same_seed_same_interval_other_seed_may_differ():
    values = np.random.default_rng(5).normal(0.5, 0.1, size=12)
    assert bootstrap_ci(values, seed=3) == bootstrap_ci(values, seed=3)
    assert bootstrap_ci(values, seed=3) != bootstrap_ci(values, seed=4)


def test_large_sample_covers_the_true_mean_with_the_normal_width():
    # 400 draws of N(0.3, 0.1^2): the 95% interval of the mean is about +-1.96 * 0.1 / 20.
    values = np.random.default_rng(11).normal(0.3, 0.1, size=400)
    interval = bootstrap_ci(values, n_resamples=4000)
    assert interval.low < 0.3 < interval.high
    assert interval.high - interval.low == pytest.approx(2 * 1.96 * 0.1 / 20, rel=0.2)


def test_higher_confidence_gives_a_wider_interval():
    values = np.random.default_rng(2).uniform(size=30)
    narrow, wide = bootstrap_ci(values, confidence=0.8), bootstrap_ci(values, confidence=0.99)
    assert wide.low < narrow.low and wide.high > narrow.high


@pytest.mark.parametrize("bad", [[], [0.1, float("nan")], [float("inf")]])
def test_bad_values_are_refused(bad):
    with pytest.raises(ValueError):
        bootstrap_ci(bad)


# --- claim_verdict --------------------------------------------------------------------------


def iv(low: float, high: float) -> Interval:
    return Interval((low + high) / 2, low, high)


@pytest.mark.parametrize(
    ("left", "op", "right", "margin", "verdict"),
    [
        # '>' with no margin
        (iv(0.8, 0.9), ">", iv(0.5, 0.7), 0.0, "holds"),
        (iv(0.5, 0.7), ">", iv(0.8, 0.9), 0.0, "fails"),
        (iv(0.6, 0.85), ">", iv(0.5, 0.7), 0.0, "undecided"),
        (iv(0.5, 0.7), ">", iv(0.6, 0.85), 0.0, "undecided"),
        (iv(0.7, 0.9), ">", iv(0.5, 0.7), 0.0, "undecided"),  # touching, in the claimed order
        (iv(0.5, 0.7), ">", iv(0.7, 0.9), 0.0, "fails"),  # touching, against it
        (iv(0.5, 0.5), ">", iv(0.5, 0.5), 0.0, "fails"),  # a tie shows no difference
        (iv(0.0, 0.0), ">", iv(0.0, 0.0), 0.0, "fails"),  # both rows at success 0.000
        (iv(0.5, 0.5), ">", iv(0.25, 0.25), 0.0, "holds"),
        # '<' mirrors '>'
        (iv(0.5, 0.7), "<", iv(0.8, 0.9), 0.0, "holds"),
        (iv(0.8, 0.9), "<", iv(0.5, 0.7), 0.0, "fails"),
        (iv(0.6, 0.85), "<", iv(0.5, 0.7), 0.0, "undecided"),
        (iv(0.25, 0.25), "<", iv(0.25, 0.25), 0.0, "fails"),
        # margins: the difference must exceed the margin
        (iv(0.9, 0.95), ">", iv(0.5, 0.55), 0.25, "holds"),  # at least 0.35 > 0.25
        (iv(0.9, 0.95), ">", iv(0.5, 0.55), 0.375, "undecided"),  # 0.35 .. 0.45 around it
        (iv(0.9, 0.95), ">", iv(0.5, 0.55), 0.5, "fails"),  # at most 0.45 <= 0.5
        (iv(0.9, 0.95), ">", iv(0.5, 0.55), 0.45, "fails"),  # at most exactly the margin
        (iv(0.0, 0.0), "<", iv(0.75, 0.75), 0.5, "holds"),  # 'only phase 2 far below'
        (iv(0.5, 0.5), "<", iv(0.75, 0.75), 0.5, "fails"),  # below, but not far below
        (iv(0.0, 0.25), "<", iv(0.5, 1.0), 0.5, "undecided"),  # 0.25 .. 1.0 around 0.5
    ],
)
def test_claim_verdicts(left, op, right, margin, verdict):
    assert claim_verdict(left, right, op, margin) == verdict


def test_mirror_symmetry():
    rng = np.random.default_rng(0)
    for _ in range(200):
        a, b = sorted(rng.uniform(size=2)), sorted(rng.uniform(size=2))
        left, right, margin = iv(*a), iv(*b), float(rng.uniform(0, 0.3))
        assert claim_verdict(left, right, ">", margin) == claim_verdict(right, left, "<", margin)


def test_bad_op_or_margin_is_refused():
    with pytest.raises(ValueError):
        claim_verdict(iv(0, 1), iv(0, 1), ">=", 0.0)
    with pytest.raises(ValueError):
        claim_verdict(iv(0, 1), iv(0, 1), ">", -0.1)


# --- the paper's Table I --------------------------------------------------------------------

# Typed in from the paper (TABLE I, STATISTICAL RESULTS): final success, final unsafety, total
# unsafety. The recipe must carry exactly these numbers.
PAPER_TABLE_I = {
    "MADDPG": (0.849, 0.122, 0.246),
    "SAILR-MADDPG": (0.902, 0.091, 0.198),
    "DS-MADDPG": (0.935, 0.043, 0.064),
    "only phase 1": (0.853, 0.088, 0.084),
    "only phase 2": (0.006, 0.375, 0.201),
    "MATD3": (0.781, 0.206, 0.361),
    "SAILR-MATD3": (0.858, 0.139, 0.243),
    "DS-MATD3": (0.911, 0.070, 0.079),
}


def test_recipe_carries_the_papers_table_exactly():
    recipe = load_recipe(TABLE1)
    assert [row.label for row in recipe.rows] == list(PAPER_TABLE_I)
    for row in recipe.rows:
        ours = tuple(getattr(row.paper, column) for column in COLUMNS)
        assert ours == PAPER_TABLE_I[row.label], row.label


# --- collect() on real runs -----------------------------------------------------------------


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory) -> list[Path]:
    """Two seeds of the tiny DS-MADDPG spec, trained for real (about 10 s each)."""
    root = tmp_path_factory.mktemp("report-runs")
    runs = []
    for seed in (0, 1):
        run = root / f"ds-s{seed}"
        train(load_spec(TINY).model_copy(update={"seed": seed}), run, threads=1)
        runs.append(run)
    return runs


@pytest.fixture(scope="module")
def report(tiny_runs) -> Report:
    recipe = load_recipe(TABLE1)
    runs = {
        "DS-MADDPG": tiny_runs,  # both seeds
        "MADDPG": [tiny_runs[0], tiny_runs[1].parent / "never-ran"],  # a failed seed
        "only phase 1": [tiny_runs[1]],
    }
    shielded = [json.loads((run / "eval.json").read_text())["shielded"] for run in tiny_runs]
    extra = {"MADDPG + execution shield": [{**shielded[0], "seed": 0}, None]}
    return collect(recipe, runs, extra, budget="smoke", seeds=[0, 1])


def _eval(run: Path) -> dict:
    return json.loads((run / "eval.json").read_text())


def _intervention(run: Path) -> np.ndarray:
    """metrics.csv's intervention rates over the intervene-mode windows."""
    with open(run / "metrics.csv", newline="") as file:
        rows = [row for row in csv.DictReader(file) if row["mode"] == "intervene"]
    return np.array([float(row["intervention_rate"]) for row in rows])


def test_collect_takes_each_column_from_eval_json(report, tiny_runs):
    row = report.row("DS-MADDPG")
    evals = [_eval(run) for run in tiny_runs]
    expected = {
        "final_success": [e["shielded"]["success_rate"] for e in evals],
        "final_unsafety": [e["shielded"]["unsafety_rate"] for e in evals],
        "total_unsafety": [e["training"]["total_unsafety_rate"] for e in evals],
        "unshielded_success": [e["unshielded"]["success_rate"] for e in evals],
        "unshielded_unsafety": [e["unshielded"]["unsafety_rate"] for e in evals],
        "intervention_early": [float(np.mean(_intervention(run)[:10])) for run in tiny_runs],
        "intervention_late": [float(np.mean(_intervention(run)[-10:])) for run in tiny_runs],
    }
    assert set(row.cells) == set(expected)
    for column, values in expected.items():
        cell = row.cells[column]
        assert cell.values == values
        assert cell.seeds == [0, 1]
        assert cell.mean == pytest.approx(np.mean(values))
        assert cell.interval == bootstrap_ci(values)
        assert cell.beyond_paper == (column in EXTRA_COLUMNS)
    assert row.cells["final_success"].paper == 0.935
    assert row.cells["final_success"].diff == pytest.approx(row.cells["final_success"].mean - 0.935)
    assert row.cells["unshielded_success"].paper is None
    assert [run.training_episodes for run in row.runs] == [80, 80]


def test_missing_seeds_and_rows_are_reported_not_fatal(report):
    maddpg = report.row("MADDPG")
    assert [run.status for run in maddpg.runs] == ["ok", "missing"]
    assert maddpg.runs[1].seed == 1 and "no run directory" in maddpg.runs[1].reason
    assert maddpg.cells["final_success"].n_seeds == 1
    assert maddpg.cells["final_success"].expected == 2
    never = report.row("MATD3")  # not in `runs` at all
    assert all(run.status == "missing" for run in never.runs) and len(never.runs) == 2
    assert never.cells["final_success"].interval is None
    assert never.cells["final_success"].diff is None


def test_execution_shield_rows(report, tiny_runs):
    extra = report.row("MADDPG + execution shield")
    assert extra.kind == "execution_shield"
    assert set(extra.cells) == {"final_success", "final_unsafety"}  # no training: no total
    assert all(cell.beyond_paper and cell.paper is None for cell in extra.cells.values())
    assert extra.cells["final_unsafety"].values == [
        _eval(tiny_runs[0])["shielded"]["unsafety_rate"]
    ]
    assert [run.status for run in extra.runs] == ["ok", "missing"]
    other = report.row("MATD3 + execution shield")  # in the recipe, not evaluated
    assert other.cells["final_success"].interval is None


def test_claims_carry_both_intervals_and_a_verdict(report):
    assert len(report.claims) == len(load_recipe(TABLE1).claims)
    first = report.claims[0]  # DS-MADDPG final success > MADDPG
    assert (first.left_row, first.right_row, first.op) == ("DS-MADDPG", "MADDPG", ">")
    assert first.left == report.row("DS-MADDPG").cells["final_success"].interval
    assert first.right == report.row("MADDPG").cells["final_success"].interval
    assert first.verdict == claim_verdict(first.left, first.right, ">", 0.0)
    by_text = {claim.text: claim for claim in report.claims}
    assert by_text["DS-MATD3 final success > MATD3 (§III.C)"].verdict == "missing"
    far_below = next(c for c in report.claims if c.margin > 0)
    assert far_below.margin == 0.3 and far_below.verdict == "missing"  # only phase 2 never ran


def test_a_claim_may_compare_an_execution_shield_row(tiny_runs):
    """An evaluation-only row (a policy under a re-chosen shield) is judged like a trained one."""
    recipe = load_recipe(TABLE1)
    claim = recipe.claims[0].model_copy(
        update={
            "text": "MADDPG + execution shield: final unsafety < MADDPG",
            "left": recipe.claims[0].left.model_copy(
                update={"row": "MADDPG + execution shield", "column": "final_unsafety"}
            ),
            "op": "<",
            "right": recipe.claims[0].right.model_copy(update={"column": "final_unsafety"}),
        }
    )
    recipe = recipe.model_copy(update={"claims": [claim]})
    shielded = [_eval(run)["shielded"] for run in tiny_runs]
    extra = {"MADDPG + execution shield": [{**s, "seed": i} for i, s in enumerate(shielded)]}
    report = collect(recipe, {"MADDPG": tiny_runs}, extra, budget="smoke", seeds=[0, 1])
    (judged,) = report.claims
    left = report.row("MADDPG + execution shield").cells["final_unsafety"].interval
    right = report.row("MADDPG").cells["final_unsafety"].interval
    assert left == bootstrap_ci([s["unsafety_rate"] for s in shielded])
    assert (judged.left, judged.right) == (left, right)
    assert judged.verdict == claim_verdict(left, right, "<", 0.0)


def test_json_round_trip_is_complete(report, tmp_path):
    text = report.to_json()
    data = json.loads(text)
    assert (
        data["rows"][2]["cells"]["final_success"]["mean"]
        == report.row("DS-MADDPG").cells["final_success"].mean
    )
    assert Report.from_dict(data).to_json() == text


def test_write_report_files_parse(report, tmp_path):
    paths = write_report(report, tmp_path / "out")
    assert sorted(p.name for p in paths) == ["report.csv", "report.json", "report.md"]
    markdown = (tmp_path / "out" / "report.md").read_text()
    assert "| DS-MADDPG |" in markdown and "0.935" in markdown
    assert "Beyond the paper" in markdown and "MADDPG + execution shield" in markdown
    assert "### Claims of the paper" in markdown and "Missing runs" in markdown
    with open(tmp_path / "out" / "report.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    assert tuple(rows[0]) == CSV_COLUMNS
    # 8 rows x 7 columns + 2 execution-shield rows x 2 columns
    assert len(rows) == 8 * 7 + 2 * 2
    ds = next(r for r in rows if r["row"] == "DS-MADDPG" and r["column"] == "final_unsafety")
    cell = report.row("DS-MADDPG").cells["final_unsafety"]
    assert float(ds["mean"]) == cell.mean and float(ds["paper"]) == 0.043
    assert ds["n_seeds"] == "2" and ds["beyond_paper"] == "false"
    missing = next(r for r in rows if r["row"] == "MATD3" and r["column"] == "final_success")
    assert missing["mean"] == "" and missing["n_seeds"] == "0"
    back = load_report(tmp_path / "out")
    # Paths are stored relative to the report directory, so a committed report names no
    # directory of the machine that made it; they lead to the same runs.
    pairs = [
        (a, b)
        for r, s in zip(report.rows, back.rows, strict=True)
        for a, b in zip(r.runs, s.runs, strict=True)
    ]
    assert any(a.path for a, _ in pairs)
    for original, stored in pairs:
        if original.path is None:
            assert stored.path is None
            continue
        assert not Path(stored.path).is_absolute()
        assert (tmp_path / "out" / stored.path).resolve() == Path(original.path).resolve()
        stored.path = original.path
    assert back.to_json() == report.to_json()


def test_render_shows_ours_beside_the_paper(report):
    console = Console(record=True, width=200)
    render_report(report, console)
    text = console.export_text()
    ds = report.row("DS-MADDPG").cells["final_success"].interval
    assert f"{ds.mean:.3f} [{ds.low:.3f}, {ds.high:.3f}]" in text
    assert "(paper 0.935" in text
    assert "Beyond the paper" in text and "Claims of the paper" in text
    assert "missing" in text
