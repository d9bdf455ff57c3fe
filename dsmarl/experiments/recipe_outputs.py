"""A recipe's outputs from its runs: the report (one builder for `dsmarl reproduce` and `dsmarl
report`), runs.json, the figures, and the reproduction's wall time from reproduce-log.json."""

from __future__ import annotations

import json
from pathlib import Path

from rich.console import Console

from dsmarl.common.files import relative_path
from dsmarl.experiments.budget_dir import LOG_NAME, BudgetDir
from dsmarl.experiments.derived_evaluations import execution_shield_results, precision_results
from dsmarl.experiments.marl_eval import write_marl_eval
from dsmarl.experiments.recipe import RecipeSpec, find_recipe, load_recipe
from dsmarl.experiments.report import collect, render_report, write_report
from dsmarl.experiments.report_model import Report
from dsmarl.experiments.run_requests import RunRequest, expand
from dsmarl.training.run_dir import RunDir


def wall_time_note(budget: BudgetDir, recipe_name: str) -> list[str]:
    """The report's line on the reproduction's own wall time, summed over its invocations."""
    log = [e for e in budget.log() if recipe_name in e.get("recipes", [])]
    if not log:
        return []
    hours = sum(e["wall_s"] for e in log) / 3600
    return [
        f"Reproduction wall time {hours:.2f} h over {len(log)} invocation(s) of `dsmarl "
        f"reproduce` ({LOG_NAME}; one killed outright counts to its last finished run)."
    ]


def write_outputs(recipe, recipe_path, requests, budget, out, console) -> tuple[Path, list[Path]]:
    """After `dsmarl reproduce`: the recipe's report, its runs.json and its figures."""
    root = BudgetDir.of(out, budget)
    report_dir = root.report_dir(recipe.name)
    runs: dict[str, list[Path]] = {}
    for request in requests:
        runs.setdefault(request.label, []).append(request.run_dir)
    report = _write_report(recipe, runs, requests, budget, root, report_dir)
    # Paths relative to the report directory, so that a committed reproduction reports again
    # from any clone of the repository.
    root.write_runs_index(recipe.name, {
        "recipe": relative_path(Path(recipe_path), report_dir), "recipe_name": recipe.name,
        "budget": budget,
        "runs": {label: [relative_path(p, report_dir) for p in paths] for label, paths in runs.items()},
    })  # fmt: skip
    render_report(report, console)
    return report_dir, write_figures(recipe, requests, report_dir)


def _write_report(
    recipe, runs, requests, budget, budget_dir: BudgetDir, report_dir: Path
) -> Report:
    """The one report builder of `reproduce` and `report`: collect, add the derived
    evaluations and the wall time, write report.md / .json / .csv."""
    extra = execution_shield_results(recipe, requests, budget_dir)
    precision = precision_results(recipe, requests, budget_dir)
    seeds = sorted({r.seed for r in requests})
    report = collect(recipe, runs, extra, budget=budget, seeds=seeds, precision=precision)
    report.notes += wall_time_note(budget_dir, recipe.name)
    write_report(report, report_dir)
    write_marl_eval(report, report_dir)  # the same runs for marl-eval and rliable
    return report


def write_figures(recipe: RecipeSpec, requests: list[RunRequest], out_dir: Path) -> list[Path]:
    """The recipe's figures from its runs' metrics.csv (rows without finished runs are left out)."""
    from dsmarl.experiments.plots import (
        plot_figure,
        plot_shield_rates,
        plot_shield_reliance,
        plot_thresholds,
    )

    runs: dict[str, list[Path]] = {}
    for request in requests:
        if RunDir(request.run_dir).metrics_file.exists():
            runs.setdefault(request.label, []).append(request.run_dir)
    # One style per row of the recipe, so a row looks the same in each of its figures.
    order = [row.label for row in recipe.rows]
    figures: list[Path] = []
    for figure in recipe.figures:
        curves = {label: runs[label] for label in figure.rows if label in runs}
        if not curves:
            continue
        out = Path(out_dir)
        figures += plot_figure(curves, out / figure.name, figure.title, row_order=order)
        figures += plot_thresholds(curves, out / f"{figure.name}-thresholds", row_order=order)
        figures += plot_shield_rates(curves, out / f"{figure.name}-shield", row_order=order)
        figures += plot_shield_reliance(curves, out / f"{figure.name}-reliance", row_order=order)
    return figures


def recipe_figures(target: str, budget: str, runs_root: Path, out: Path) -> list[Path]:
    """`dsmarl plot --recipe fig3`: a recipe's figures from the runs under `runs_root`."""
    path = find_recipe(target)
    recipe = load_recipe(path)
    return write_figures(recipe, expand(recipe, path, budget, runs_root), out)


def report_again(report_dir: Path, console: Console) -> Path:
    """`dsmarl report DIR`: collect and render the report of a reproduction again."""
    index = Path(report_dir) / "runs.json"
    if not index.exists():
        raise FileNotFoundError(
            f"{report_dir} has no runs.json; expected the report directory of a `dsmarl reproduce` (e.g. runs/quick/table1)"
        )
    saved = json.loads(index.read_text())
    recipe_path = Path(report_dir) / saved["recipe"]
    if not recipe_path.exists() and "recipe_name" in saved:
        # The report directory was moved or copied away from the recipe it was made with.
        recipe_path = find_recipe(saved["recipe_name"])
        console.print(f"{index}: its recipe is not at {saved['recipe']}; using {recipe_path}")
    recipe = load_recipe(recipe_path)
    runs = {label: [Path(report_dir) / p for p in paths] for label, paths in saved["runs"].items()}
    orphans = sorted(set(runs) - {row.label for row in recipe.rows})
    if orphans:
        # runs.json is keyed by label: a row renamed in the recipe would report as "not run".
        console.print(
            f"warning: {index} has runs for {', '.join(map(repr, orphans))}, which {recipe_path} "
            "has no row for (a renamed label? rename it in runs.json too)"
        )
    requests = [
        RunRequest(label, _seed_of(p), None, p) for label, paths in runs.items() for p in paths
    ]  # type: ignore[arg-type]
    report = _write_report(
        recipe,
        runs,
        requests,
        saved["budget"],
        BudgetDir(Path(report_dir).parent),
        Path(report_dir),
    )
    render_report(report, console)
    return Path(report_dir)


def _seed_of(run_dir: Path) -> int:
    seed = RunDir(run_dir).seed()
    if seed is None:
        raise ValueError(f"{run_dir}: no manifest.json and no -sSEED in its name")
    return seed
