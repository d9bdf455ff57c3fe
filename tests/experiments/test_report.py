"""The report: the paper's Table I, collect() on real runs, its verdicts and its files (the
statistics themselves: test_stats.py)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from dsmarl.experiments.claims import ClaimSample, judge_claims
from dsmarl.experiments.recipe import COLUMNS, load_recipe
from dsmarl.experiments.report import (
    CSV_COLUMNS,
    EXTRA_COLUMNS,
    VERDICT_RULE,
    Report,
    collect,
    load_report,
    render_report,
    report_markdown,
    write_report,
)
from dsmarl.experiments.stats import t_interval
from dsmarl.spec import load_spec
from dsmarl.training import train

ROOT = Path(__file__).resolve().parents[2]
TABLE1 = ROOT / "reproduce" / "table1.yaml"
TINY = ROOT / "tests" / "training" / "tiny-ds.yaml"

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
    return collect(recipe, _runs(tiny_runs), _extra(tiny_runs), budget="smoke", seeds=[0, 1])


def _runs(tiny_runs: list[Path]) -> dict[str, list[Path]]:
    return {
        "DS-MADDPG": tiny_runs,  # both seeds
        "MADDPG": [tiny_runs[0], tiny_runs[1].parent / "never-ran"],  # a failed seed
        "only phase 1": [tiny_runs[1]],
    }


def _extra(tiny_runs: list[Path]) -> dict[str, list]:
    shielded = [json.loads((run / "eval.json").read_text())["shielded"] for run in tiny_runs]
    return {"MADDPG + execution shield": [{**shielded[0], "seed": 0}, None]}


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
        assert cell.interval == t_interval(values)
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
    by_text = {claim.text: claim for claim in report.claims}
    assert by_text["DS-MATD3 final success > MATD3 (§III.C)"].verdict == "missing"
    far_below = next(c for c in report.claims if c.margin > 0)
    assert far_below.margin == 0.3 and far_below.verdict == "missing"  # only phase 2 never ran
    assert far_below.test is None


def test_claims_are_judged_together_over_the_claims_with_data(report):
    """Holm's adjustment runs over the report's claims that have both cells: the same tests as
    judge_claims on those claims alone, in the recipe's order."""
    recipe = load_recipe(TABLE1)
    present = [c for c in report.claims if c.verdict != "missing"]
    assert present and len(present) < len(report.claims)
    samples = []
    for claim, spec in zip(report.claims, recipe.claims, strict=True):
        if claim.verdict == "missing":
            continue
        left = report.row(spec.left.row).cells[spec.left.column].values
        right = report.row(spec.right.row).cells[spec.right.column].values
        samples.append(ClaimSample(left, right, spec.op, spec.margin))
    assert [c.test for c in present] == judge_claims(samples)
    assert all(c.verdict == c.test.verdict for c in present)
    # MADDPG has one seed here: a claim against it has no test, and says why.
    first = report.claims[0]
    assert first.verdict == "undecided" and "fewer than 2 seeds" in first.test.reason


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
    left = report.row("MADDPG + execution shield").cells["final_unsafety"]
    right = report.row("MADDPG").cells["final_unsafety"]
    assert left.values == [s["unsafety_rate"] for s in shielded]
    assert left.interval == t_interval(left.values)
    assert (judged.left, judged.right) == (left.interval, right.interval)
    (expected,) = judge_claims([ClaimSample(left.values, right.values, "<")])
    assert judged.test == expected and judged.verdict == expected.verdict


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
    assert tuple(rows[0]) == (*CSV_COLUMNS, "seed_0", "seed_1")
    # 8 rows x 7 columns + 2 execution-shield rows x 2 columns
    assert len(rows) == 8 * 7 + 2 * 2
    ds = next(r for r in rows if r["row"] == "DS-MADDPG" and r["column"] == "final_unsafety")
    cell = report.row("DS-MADDPG").cells["final_unsafety"]
    assert float(ds["mean"]) == cell.mean and float(ds["paper"]) == 0.043
    assert (float(ds["low"]), float(ds["high"])) == (cell.interval.low, cell.interval.high)
    assert [float(ds["seed_0"]), float(ds["seed_1"])] == cell.values  # every seed's value
    assert ds["n_seeds"] == "2" and ds["beyond_paper"] == "false"
    one = next(r for r in rows if r["row"] == "MADDPG" and r["column"] == "final_success")
    assert one["seed_1"] == "" and one["low"] == "" and one["n_seeds"] == "1"  # no interval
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


def test_markdown_states_the_interval_and_the_verdict_rule(report):
    markdown = report_markdown(report)
    assert "95% t-interval over 1-2 seeds" in markdown  # MADDPG has 1 seed, DS-MADDPG 2
    assert "(n = 1, no interval)" in markdown
    assert VERDICT_RULE in markdown and "Holm" in VERDICT_RULE
    assert "| difference [95% Welch] | adjusted p | P(improvement) |" in markdown
    assert {c.verdict for c in report.claims} <= {"holds", "contradicted", "undecided", "missing"}


def test_the_files_are_the_same_from_the_same_runs(report, tiny_runs, tmp_path):
    """`dsmarl report DIR` must rewrite a committed report byte for byte: no time stamp."""
    first = write_report(report, tmp_path / "first")
    again = collect(
        load_recipe(TABLE1), _runs(tiny_runs), _extra(tiny_runs), budget="smoke", seeds=[0, 1]
    )
    second = write_report(again, tmp_path / "second")
    for a, b in zip(first, second, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


def test_a_report_of_another_version_is_refused_with_what_to_do(report, tmp_path):
    data = json.loads(report.to_json())
    data["report_version"] = 1
    with pytest.raises(ValueError, match="dsmarl report DIR"):
        Report.from_dict(data)


def test_render_shows_ours_beside_the_paper(report):
    console = Console(record=True, width=200)
    render_report(report, console)
    text = console.export_text()
    ds = report.row("DS-MADDPG").cells["final_success"].interval
    assert f"{ds.mean:.3f} [{ds.low:.3f}, {ds.high:.3f}]" in text
    assert "(paper 0.935" in text
    assert "Beyond the paper" in text and "Claims of the paper" in text
    assert "missing" in text and "t-interval over 1-2 seeds" in text
    assert "Holm" in text and "fewer than 2 seeds" in text


def test_a_recipe_without_paper_values_reports_no_paper_columns(tiny_runs):
    """A task the paper never ran (MPE's simple_spread): no 'paper' columns, no empty cells."""
    base = load_recipe(TABLE1)
    rows = [row.model_copy(update={"paper": type(row.paper)()}) for row in base.rows]
    recipe = base.model_copy(update={"rows": rows})
    report = collect(recipe, _runs(tiny_runs), _extra(tiny_runs), budget="smoke", seeds=[0, 1])
    markdown = report_markdown(report)
    assert markdown.startswith(f"## {report.name}\n") and "paper (ours" not in markdown
    assert (
        "| Algorithm | Final success rate | Final unsafety rate | Total unsafety rate | seeds |"
        in (markdown)
    )
    assert "### Shielded and unshielded final policies" in markdown
    assert "Claims of the paper" in markdown  # the claims are still the paper's
    console = Console(record=True, width=200)
    render_report(report, console)
    assert "ours vs the paper" not in console.export_text()
    with_paper = report_markdown(
        collect(base, _runs(tiny_runs), _extra(tiny_runs), budget="smoke", seeds=[0, 1])
    )
    assert "ours vs the paper" in with_paper and "paper (ours − paper)" in with_paper


def _with_measures(run: Path, tmp_path: Path, measures: dict) -> Path:
    """A copy of a finished run whose final evaluation reports task measures."""
    import shutil

    copy = tmp_path / run.name
    shutil.copytree(run, copy)
    evaluation = _eval(copy)
    evaluation["shielded"]["measures"] = measures
    (copy / "eval.json").write_text(json.dumps(evaluation))
    return copy


def test_a_recipe_s_measures_are_cells_with_intervals_and_claims_may_name_them(tiny_runs, tmp_path):
    base = load_recipe(TABLE1)
    claim = base.claims[0].model_copy(
        update={
            "text": "DS-MADDPG occupied landmarks > only phase 1",
            "left": base.claims[0].left.model_copy(update={"column": "occupied_landmarks"}),
            "right": base.claims[0].right.model_copy(
                update={"row": "only phase 1", "column": "occupied_landmarks"}
            ),
        }
    )
    recipe = base.model_copy(
        update={"measures": ["occupied_landmarks", "mean_return"], "claims": [claim]}
    )
    runs = [
        _with_measures(run, tmp_path / str(i), {"occupied_landmarks": value})
        for i, (run, value) in enumerate(zip(tiny_runs, [2.0, 2.5], strict=True))
    ]
    report = collect(
        recipe, {"DS-MADDPG": runs, "only phase 1": [runs[0]]}, budget="smoke", seeds=[0, 1]
    )
    cell = report.row("DS-MADDPG").cells["occupied_landmarks"]
    assert cell.values == [2.0, 2.5] and cell.interval == t_interval([2.0, 2.5])
    returns = report.row("DS-MADDPG").cells["mean_return"]
    assert returns.values == [_eval(run)["shielded"]["mean_return"] for run in tiny_runs]
    assert report.claims[0].left_column == "occupied_landmarks"
    assert report.claims[0].verdict == "undecided"  # one seed on the right: no test
    markdown = report_markdown(report)
    assert "### The task's own measures" in markdown and "| occupied_landmarks |" in markdown
    assert Report.from_dict(json.loads(report.to_json())).to_json() == report.to_json()


def test_a_claim_on_a_column_the_recipe_does_not_have_is_refused(tmp_path):
    text = TABLE1.read_text().replace("column: final_success}", "column: occupied}", 1)
    (tmp_path / "table1.yaml").write_text(text.replace("../specs/", str(ROOT / "specs") + "/"))
    with pytest.raises(Exception, match="unknown column 'occupied'"):
        load_recipe(tmp_path / "table1.yaml")


def _with_periodic_measure(run: Path, values: dict[int, float]) -> None:
    """Give a run's metrics.csv an eval_occupied_landmarks column: `values` by episodes."""
    with open(run / "metrics.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    columns = [*rows[0], "eval_occupied_landmarks"]
    for row in rows:
        row["eval_occupied_landmarks"] = values.get(int(row["episodes"]), "")
    with open(run / "metrics.csv", "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=columns, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)


def test_the_measures_during_training_are_the_periodic_evaluations_over_seeds(tiny_runs, tmp_path):
    recipe = load_recipe(TABLE1).model_copy(update={"measures": ["occupied_landmarks"]})
    runs = [_with_measures(run, tmp_path / str(i), {}) for i, run in enumerate(tiny_runs)]
    with open(runs[0] / "metrics.csv", newline="") as file:
        episodes = [int(row["episodes"]) for row in csv.DictReader(file)]
    first, last = episodes[0], episodes[-1]
    _with_periodic_measure(runs[0], {first: 0.5, last: 2.0})
    _with_periodic_measure(runs[1], {last: 3.0})  # this seed did not evaluate at `first`
    report = collect(recipe, {"DS-MADDPG": runs}, budget="smoke", seeds=[0, 1])

    (curve,) = report.curves  # rows without runs, and mean_return, have no curve
    assert (curve.row, curve.measure, curve.episodes) == (
        "DS-MADDPG",
        "occupied_landmarks",
        [first, last],
    )
    early, late = curve.points
    assert early.values == [0.5] and early.seeds == [0] and early.expected == 2
    assert late.values == [2.0, 3.0] and late.interval == t_interval([2.0, 3.0])
    markdown = report_markdown(report)
    assert "### The task's measures during training" in markdown
    assert f"| Algorithm | {first:,} | {last:,} |" in markdown
    assert Report.from_dict(json.loads(report.to_json())).to_json() == report.to_json()


def test_a_report_without_periodic_measures_has_no_curves_key(report):
    assert report.curves == [] and "curves" not in json.loads(report.to_json())
