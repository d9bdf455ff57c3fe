"""A recipe's report: our numbers over seeds beside the paper's, and the paper's claims checked.

    report = collect(recipe, runs={"MADDPG": [run_s0, run_s1, run_s2], ...},
                     execution_shield={"MADDPG + execution shield": [shielded_s0, ...]},
                     budget="quick")
    render_report(report, Console())          # rich tables on the terminal
    write_report(report, "runs/quick/table1")  # report.md, report.csv, report.json
    load_report("runs/quick/table1")           # the Report back, for `dsmarl report`

Every cell is the mean over seeds with its 95% Student t-interval, and every claim a Welch test
with Holm's adjustment over the report's claims (dsmarl.experiments.stats, design §11). A seed
whose run failed or is unfinished is listed as missing, and the cell is computed from the seeds
that remain (shown as e.g. "2/3 seeds"); a cell with no seed at all is "missing", and so is the
verdict of a claim that needs it. The files hold no time stamp: `dsmarl report DIR` writes them
again byte for byte from the same runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from dsmarl.common.files import atomic_write_text, read_json, relative_path
from dsmarl.experiments.claims import ClaimSample, judge_claims
from dsmarl.experiments.recipe import COLUMNS, RecipeSpec
from dsmarl.experiments.report_csv import CSV_COLUMNS, report_csv
from dsmarl.experiments.report_curves import measure_curves
from dsmarl.experiments.report_format import VERDICT_RULE, format_interval, report_markdown
from dsmarl.experiments.report_model import (
    _EVAL_KEYS,
    _EXECUTION_SHIELD_KEYS,
    COLUMN_TITLES,
    EXTRA_COLUMNS,
    INTERVENTION_WINDOWS,
    REPORT_FILES,
    REPORT_VERSION,
    Cell,
    ClaimResult,
    Report,
    RowResult,
    SeedRun,
)
from dsmarl.experiments.report_terminal import render_report
from dsmarl.experiments.stats import METHODS, t_interval
from dsmarl.training.run_dir import RunDir

__all__ = [
    "COLUMN_TITLES",
    "CSV_COLUMNS",
    "EXTRA_COLUMNS",
    "REPORT_FILES",
    "REPORT_VERSION",
    "VERDICT_RULE",
    "Cell",
    "ClaimResult",
    "Report",
    "RowResult",
    "SeedRun",
    "collect",
    "format_interval",
    "load_report",
    "render_report",
    "report_csv",
    "report_markdown",
    "write_report",
]


def _read_run(path: Path) -> tuple[SeedRun, dict[str, Any] | None]:
    """Read a run directory's eval.json; a missing, failed or unfinished run is not an error."""
    run_dir = RunDir(path)
    try:
        manifest = run_dir.manifest() or {}
    except (OSError, ValueError) as error:
        return SeedRun(None, str(path), "missing", f"unreadable manifest.json: {error}"), None
    seed = manifest.get("seed")
    if not run_dir.path.is_dir():
        return SeedRun(None, str(path), "missing", "no run directory"), None
    status = manifest.get("status")
    if status not in (None, "finished"):
        reason = f"run {status}"
        if manifest.get("error"):
            reason += f": {str(manifest['error']).splitlines()[0]}"
        return SeedRun(seed, str(path), "missing", reason), None
    if not run_dir.eval_file.exists():
        return SeedRun(seed, str(path), "missing", "no eval.json (run unfinished?)"), None
    try:
        result = run_dir.evaluation()
    except (OSError, ValueError) as error:
        return SeedRun(seed, str(path), "missing", f"unreadable eval.json: {error}"), None
    result = {**result, "intervention": _intervention_early_and_late(run_dir)}
    run = SeedRun(
        seed,
        str(path),
        "ok",
        training_episodes=result.get("training", {}).get("episodes"),
        evaluation_episodes=result.get("shielded", {}).get("episodes"),
        wall_time_s=manifest.get("wall_time_s"),
        threads=manifest.get("threads", {}).get("torch"),
        attempts=len(manifest.get("attempts", [])) or None,
        cpu=(manifest.get("machine") or {}).get("llvm_host_cpu"),
    )
    return run, result


def _intervention_early_and_late(run_dir: RunDir) -> dict[str, float | None]:
    """Mean intervention rate over the first and the last windows in intervene mode."""
    rates = [
        float(row["intervention_rate"])
        for row in run_dir.metric_rows()
        if row.get("mode") == "intervene" and row.get("intervention_rate")
    ]
    if not rates:
        return {"early": None, "late": None}
    k = INTERVENTION_WINDOWS
    return {"early": float(np.mean(rates[:k])), "late": float(np.mean(rates[-k:]))}


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(value) else None


def _cell(
    column: str,
    seeds: Sequence[int | None],
    values: Sequence[float | None],
    paper: float | None,
    beyond_paper: bool,
    confidence: float,
) -> Cell:
    kept = [(seed, value) for seed, value in zip(seeds, values, strict=True) if value is not None]
    numbers = [value for _, value in kept]
    interval = t_interval(numbers, confidence) if numbers else None
    return Cell(
        column, [seed for seed, _ in kept], numbers, len(values), interval, paper, beyond_paper
    )


def _paper_row(
    recipe: RecipeSpec,
    index: int,
    paths: Sequence[Path],
    default_seeds: Sequence[int],
    confidence: float,
) -> RowResult:
    spec_row = recipe.rows[index]
    runs: list[SeedRun] = []
    results: list[dict[str, Any] | None] = []
    for position, path in enumerate(paths):
        run, result = _read_run(path)
        if run.seed is None and len(paths) == len(default_seeds):
            run.seed = default_seeds[position]  # paths are given in seed order
        runs.append(run)
        results.append(result)
    if not paths:  # the row was not run at all: every seed is missing
        runs = [SeedRun(seed, None, "missing", "not run") for seed in default_seeds]
        results = [None] * len(default_seeds)
    seeds = [run.seed for run in runs]
    cells = {}
    for column in (*COLUMNS, *EXTRA_COLUMNS):
        part, key = _EVAL_KEYS[column]
        values = [None if r is None else _number(r.get(part, {}).get(key)) for r in results]
        paper = getattr(spec_row.paper, column) if column in COLUMNS else None
        cells[column] = _cell(column, seeds, values, paper, column not in COLUMNS, confidence)
    for measure in recipe.measures:
        values = [
            None if r is None else measure_value(r.get("shielded", {}), measure) for r in results
        ]
        cells[measure] = _cell(measure, seeds, values, None, True, confidence)
    return RowResult(spec_row.label, "paper", spec_row.spec, runs, cells)


def measure_value(evaluation: dict[str, Any], measure: str) -> float | None:
    """A task measure of an evaluation (eval.json's shielded part, or an execution-shield
    evaluation): its `measures` entry, or its mean_return."""
    if measure == "mean_return":
        return _number(evaluation.get("mean_return"))
    return _number((evaluation.get("measures") or {}).get(measure))


def _execution_shield_row(
    label: str,
    source: str,
    results: Sequence[dict[str, Any] | None],
    default_seeds: Sequence[int],
    confidence: float,
    measures: Sequence[str] = (),
) -> RowResult:
    runs = []
    seeds: list[int | None] = []
    kept: list[dict[str, Any] | None] = []
    if not results:
        results = [None] * len(default_seeds)
    for index, result in enumerate(results):
        fallback = default_seeds[index] if len(results) == len(default_seeds) else None
        seed = result.get("seed", fallback) if isinstance(result, dict) else fallback
        seeds.append(seed)
        if not isinstance(result, dict) or result.get("error"):
            reason = result.get("error") if isinstance(result, dict) else "no evaluation"
            runs.append(SeedRun(seed, None, "missing", str(reason)))
            kept.append(None)
        else:
            path = result.get("path", result.get("run"))
            runs.append(SeedRun(seed, path, "ok", evaluation_episodes=result.get("episodes")))
            kept.append(result)
    cells = {}
    for column, key in _EXECUTION_SHIELD_KEYS.items():
        values = [None if r is None else _number(r.get(key)) for r in kept]
        cells[column] = _cell(column, seeds, values, None, True, confidence)
    for measure in measures:
        values = [None if r is None else measure_value(r, measure) for r in kept]
        cells[measure] = _cell(measure, seeds, values, None, True, confidence)
    return RowResult(label, "execution_shield", source, runs, cells)


def collect(
    recipe: RecipeSpec,
    runs: dict[str, list[Path]],
    execution_shield: dict[str, list[dict[str, Any] | None]] | None = None,
    *,
    budget: str | None = None,
    seeds: Sequence[int] | None = None,
    confidence: float = 0.95,
    precision: dict[str, list[dict[str, float | None] | None]] | None = None,
) -> Report:
    """Build the report of `recipe` from its run directories.

    runs: row label -> that row's run directories, one per seed (a directory that does not exist,
    or whose run failed or is unfinished, is reported as a missing seed). execution_shield: extra
    row label -> one dict per seed with the keys of eval.json's "shielded" part (optionally
    "seed", and "path" or "run"; None, or a dict with "error", is a missing seed: pass one rather
    than leaving the seed out, so that it is counted). budget: the budget's name, shown with its
    settings from the recipe. precision: row label -> one {category: the shield's precision}
    per seed (None: missing), added to the row as `precision_<category>` cells.
    """
    execution_shield = execution_shield or {}
    seed_list = list(recipe.seeds if seeds is None else seeds)
    rows = [
        _paper_row(recipe, index, runs.get(row.label, []), seed_list, confidence)
        for index, row in enumerate(recipe.rows)
    ]
    for row in rows:
        _add_precision_cells(row, (precision or {}).get(row.label), confidence)
    extra_rows = _execution_shield_rows(recipe, execution_shield, seed_list, confidence)
    by_label = {row.label: row for row in [*rows, *extra_rows]}
    claims = _judge_claims(recipe, by_label, confidence)
    budget_settings = recipe.budgets[budget].model_dump() if budget in recipe.budgets else {}
    finished = {
        row.label: [(run.seed, Path(run.path)) for run in row.runs if run.status == "ok"]
        for row in rows
    }
    return Report(
        name=recipe.name,
        description=recipe.description,
        budget=budget,
        budget_settings=budget_settings,
        seeds=seed_list,
        confidence=confidence,
        statistics=dict(METHODS),
        rows=rows,
        extra_rows=extra_rows,
        claims=claims,
        curves=measure_curves(recipe.measures, finished, confidence),
    )


def _add_precision_cells(row: RowResult, per_seed, confidence) -> None:
    """The shield's precision per category, over the row's seeds (design §12)."""
    if not per_seed:
        return
    names = sorted({name for entry in per_seed if entry for name in entry})
    seeds = [run.seed for run in row.runs]
    for name in names:
        values = [None if entry is None else _number(entry.get(name)) for entry in per_seed]
        row.cells[f"precision_{name}"] = _cell(
            f"precision_{name}", seeds, values, None, True, confidence
        )


def _execution_shield_rows(recipe, execution_shield, seeds, confidence) -> list:
    """The rows beyond the paper: plain policies under a DS row's final shield."""
    extra_specs = {extra.label: extra for extra in recipe.execution_shield_rows}
    labels = [*extra_specs, *(label for label in execution_shield if label not in extra_specs)]
    rows = []
    for label in labels:
        extra = extra_specs.get(label)
        source = (
            f"{extra.policy} policies under the final {extra.shield} shield of the same seed"
            if extra
            else "execution shield"
        )
        evaluations = execution_shield.get(label, [])
        rows.append(
            _execution_shield_row(label, source, evaluations, seeds, confidence, recipe.measures)
        )
    return rows


def _judge_claims(
    recipe: RecipeSpec, by_label: dict[str, RowResult], confidence: float
) -> list[ClaimResult]:
    """Every claim with both cells' values judged together (Holm is over the report's claims);
    a claim with a cell that has no seed is "missing" and not counted."""
    cells = [
        (by_label[claim.left.row].cells[claim.left.column],
         by_label[claim.right.row].cells[claim.right.column])
        for claim in recipe.claims
    ]  # fmt: skip
    present = [i for i, (left, right) in enumerate(cells) if left.values and right.values]
    samples = []
    for i in present:
        (left, right), claim = cells[i], recipe.claims[i]
        samples.append(ClaimSample(left.values, right.values, claim.op, claim.margin))
    tests = dict(zip(present, judge_claims(samples, confidence=confidence), strict=True))
    claims = []
    for index, (claim, (left, right)) in enumerate(zip(recipe.claims, cells, strict=True)):
        test = tests.get(index)
        claims.append(ClaimResult(
            claim.text, claim.left.row, claim.left.column, claim.op, claim.right.row,
            claim.right.column, claim.margin, left.interval, right.interval,
            "missing" if test is None else test.verdict, test,
        ))  # fmt: skip
    return claims


# --- formatting -----------------------------------------------------------------------------


def write_report(report: Report, out_dir: str | Path) -> list[Path]:
    """Write report.md, report.csv and report.json into `out_dir`; return their paths."""
    out_dir = Path(out_dir)
    report = _with_paths_relative_to(report, out_dir)
    texts = {
        "report.md": report_markdown(report),
        "report.csv": report_csv(report),
        "report.json": report.to_json(),
    }
    paths = []
    for name, text in texts.items():
        atomic_write_text(out_dir / name, text)
        paths.append(out_dir / name)
    return paths


def _with_paths_relative_to(report: Report, out_dir: Path) -> Report:
    """The report with each run's path relative to `out_dir`: a committed report.json then
    names no directory of the machine that made it, and reads the same from any clone."""

    def relative(run: SeedRun) -> SeedRun:
        if run.path is None:
            return run
        return replace(run, path=relative_path(run.path, out_dir))

    def rows(results: list[RowResult]) -> list[RowResult]:
        return [replace(row, runs=[relative(run) for run in row.runs]) for row in results]

    return replace(report, rows=rows(report.rows), extra_rows=rows(report.extra_rows))


def load_report(path: str | Path) -> Report:
    """Read a report back from its directory (or its report.json)."""
    path = Path(path)
    if path.is_dir():
        path = path / "report.json"
    return Report.from_dict(read_json(path))
