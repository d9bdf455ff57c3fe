"""Every committed report (Table I and the open choices at the paper's and the quick budget, MPE's
simple_spread at its published budget) says what its runs say: each cell's values are its runs' eval.json numbers, each interval the Student
t-interval of those values, each verdict the rule of design §11 recomputed here with scipy alone,
and `dsmarl report` writes report.md, .csv and .json (and marl_eval.json) again byte for byte."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console
from scipy import stats

from dsmarl.experiments import marl_eval as marl_eval_module
from dsmarl.experiments import recipe_outputs
from dsmarl.experiments import report as report_module

ROOT = Path(__file__).resolve().parents[2]
# every committed report: docs/results/BUDGET/RECIPE/report.json
REPORT_DIRS = sorted(path.parent for path in (ROOT / "docs" / "results").glob("*/*/report.json"))
assert len(REPORT_DIRS) >= 4, REPORT_DIRS  # Table I and the open choices at two budgets, at least
COLUMNS = {
    "final_success": lambda e: e["shielded"]["success_rate"],
    "final_unsafety": lambda e: e["shielded"]["unsafety_rate"],
    "total_unsafety": lambda e: e["training"]["total_unsafety_rate"],
}


def _report(report_dir: Path) -> dict:
    return json.loads((report_dir / "report.json").read_text())


def _name(report_dir: Path) -> str:
    return f"{report_dir.parent.name}/{report_dir.name}"


def _column_value(evaluation: dict, column: str) -> float:
    """A column of a run's eval.json: one of the three rates, or a task measure (MPE's occupied
    landmarks, say) of the final policy under its own shield."""
    if column in COLUMNS:
        return COLUMNS[column](evaluation)
    shielded = evaluation["shielded"]
    return shielded["mean_return"] if column == "mean_return" else shielded["measures"][column]


def _seed_values(report_dir: Path, row: dict, column: str) -> list[float]:
    runs = [report_dir / run["path"] for run in row["runs"] if run["status"] == "ok"]
    return [_column_value(json.loads((run / "eval.json").read_text()), column) for run in runs]


def _cells():
    for report_dir in REPORT_DIRS:
        for row in _report(report_dir)["rows"]:
            for column in COLUMNS:
                yield pytest.param(
                    report_dir, row, column, id=f"{_name(report_dir)}-{row['label']}-{column}"
                )


@pytest.mark.parametrize(("report_dir", "row", "column"), list(_cells()))
def test_each_cell_is_the_t_interval_of_its_runs_values(report_dir: Path, row: dict, column: str):
    cell = row["cells"][column]
    values = _seed_values(report_dir, row, column)
    assert cell["values"] == values
    n = len(values)
    if n < 2:
        assert cell["interval"] is None or cell["interval"]["n"] == n
        return
    mean, sd = float(np.mean(values)), float(np.std(values, ddof=1))
    half = stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n)
    interval = cell["interval"]
    # the formula, to scipy's t quantile of another release (about 1e-11); the bits are the
    # byte-for-byte test's
    assert interval["mean"] == pytest.approx(mean, abs=1e-12)
    assert interval["low"] == pytest.approx(mean - half, abs=1e-9)
    assert interval["high"] == pytest.approx(mean + half, abs=1e-9)


def _holm(p_values: list[float]) -> list[float]:
    order = sorted(range(len(p_values)), key=lambda i: p_values[i])
    adjusted, running = [0.0] * len(p_values), 0.0
    for rank, index in enumerate(order):
        running = max(running, min(1.0, (len(p_values) - rank) * p_values[index]))
        adjusted[index] = running
    return adjusted


def _claim_values(report_dir: Path, report: dict, label: str, column: str) -> np.ndarray:
    """A recipe row's seeds from its runs' eval.json; an evaluation row's (a policy under another
    run's shield) from its cached evaluations, as the report read them."""
    rows = {row["label"]: row for row in report["rows"]}
    if label in rows:
        return np.array(_seed_values(report_dir, rows[label], column))
    extra = {row["label"]: row for row in report["extra_rows"]}
    return np.array(extra[label]["cells"][column]["values"])


@pytest.mark.parametrize("report_dir", REPORT_DIRS, ids=_name)
def test_each_verdict_is_the_rule_recomputed_from_eval_json(report_dir: Path):
    report = _report(report_dir)
    tested, differences, p_values = [], [], []
    for claim in report["claims"]:
        left = _claim_values(report_dir, report, claim["left_row"], claim["left_column"])
        right = _claim_values(report_dir, report, claim["right_row"], claim["right_column"])
        if claim["op"] == "<":
            left, right = right, left
        margin = claim["margin"]
        undefined = min(len(left), len(right)) < 2 or (np.ptp(left) == 0 and np.ptp(right) == 0)
        if undefined:  # no test: undecided, and not in Holm's family
            assert claim["verdict"] in ("undecided", "missing"), claim["text"]
            continue
        # A two-sided Welch test of mean(left) - mean(right) = margin.
        result = stats.ttest_ind(left - margin, right, equal_var=False)
        tested.append(claim)
        differences.append(float(left.mean() - right.mean()) - margin)
        p_values.append(float(result.pvalue))
    # a report without claims (a rule's candidates: the SAILR eta sweeps) or of one seed has no
    # test; any other must test some claim
    assert tested or not report["claims"] or len(report["seeds"]) < 2, (
        "no claim of the report has a test"
    )
    for claim, difference, p in zip(tested, differences, _holm(p_values), strict=True):
        expected = "undecided"
        if p < 0.05:
            expected = "holds" if difference > 0 else "contradicted"
        assert claim["verdict"] == expected, claim["text"]
        assert claim["test"]["p_adjusted"] == pytest.approx(p, rel=1e-7, abs=1e-12)


@pytest.mark.pinned
@pytest.mark.parametrize("report_dir", REPORT_DIRS, ids=_name)
def test_dsmarl_report_writes_the_committed_report_again_byte_for_byte(
    report_dir: Path, monkeypatch
):
    written: dict[str, str] = {}
    # What `dsmarl report` would write, kept here instead of written over the committed files.
    for module in (report_module, marl_eval_module):
        monkeypatch.setattr(module, "atomic_write_text", lambda p, t: written.update({p.name: t}))
    recipe_outputs.report_again(report_dir, Console(file=io.StringIO()))
    assert sorted(written) == ["marl_eval.json", "report.csv", "report.json", "report.md"]
    for name, text in written.items():
        assert text == (report_dir / name).read_text(), name
