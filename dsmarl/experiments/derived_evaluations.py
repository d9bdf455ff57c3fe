"""Evaluations a report derives from finished runs, cached as small JSON files beside them:
the plain policies under a DS row's final shield (`execution-shield/`) and each dynamic-shield
run's shield precision (`precision/`). Computed once, then read; a cache names its runs relative
to itself, so a moved reproduction reports again (design §11).
"""

from __future__ import annotations

import os
from pathlib import Path

from dsmarl.common.files import read_json, relative_path
from dsmarl.experiments.budget_dir import BudgetDir
from dsmarl.experiments.recipe import RecipeSpec
from dsmarl.experiments.run_requests import RunRequest, slug
from dsmarl.training.run_dir import RunDir


def execution_shield_results(
    recipe: RecipeSpec, requests: list[RunRequest], budget: BudgetDir
) -> dict[str, list[dict]]:
    """Plain policies under the DS row's final shield, per seed; cached as small JSON files."""
    from dsmarl.training import evaluate_run

    runs = {(r.label, r.seed): r.run_dir for r in requests}
    seeds = sorted({r.seed for r in requests})
    results: dict[str, list[dict]] = {}
    for extra in recipe.execution_shield_rows:
        results[extra.label] = []
        for seed in seeds:
            policy, shield = runs.get((extra.policy, seed)), runs.get((extra.shield, seed))
            if policy is None or shield is None:
                continue
            if not (RunDir(policy).eval_file.exists() and RunDir(shield).eval_file.exists()):
                results[extra.label].append(None)  # a failed run: reported as missing
                continue
            cache = budget.execution_shield_cache(slug(extra.label), seed)
            if not _cache_holds(cache, policy, shield):
                evaluation = evaluate_run(
                    policy, shield_from=shield, final_thresholds=extra.final_thresholds
                )
                evaluation["seed"] = seed
                evaluation["runs_finished"] = _finished(policy, shield)
                budget.write_cache(cache, _run_paths(evaluation, cache.parent, relative_path))
            results[extra.label].append(_run_paths(read_json(cache), cache.parent, _joined))
    return results


def _finished(policy: Path, shield: Path) -> list[str | None]:
    """When the policy's and the shield's runs finished (their manifests): what a cached
    evaluation of them was made from."""
    return [(RunDir(run).manifest() or {}).get("finished") for run in (policy, shield)]


def _cache_holds(cache: Path, policy: Path, shield: Path) -> bool:
    """A cached evaluation of this policy under this shield, made from these very runs: the same
    run directories, and (where it recorded them) the same finishing times, so a run moved away
    or trained again in its place is evaluated again."""
    if not cache.exists():
        return False
    cached = _run_paths(read_json(cache), cache.parent, _joined)
    made_from = [cached.get("run", ""), cached.get("shield", {}).get("from", "")]
    same_runs = [Path(p).resolve() for p in made_from] == [
        Path(policy).resolve(),
        Path(shield).resolve(),
    ]
    stamp = cached.get("runs_finished")
    return same_runs and (stamp is None or stamp == _finished(policy, shield))


def _run_paths(evaluation: dict, directory: Path, convert) -> dict:
    """The evaluation with its run paths ("run", "shield.from") converted against `directory`:
    written relative to the cache file's directory, so a moved or copied reproduction keeps
    them true, and read back as paths from here."""
    evaluation = {**evaluation}
    if "run" in evaluation:
        evaluation["run"] = convert(evaluation["run"], directory)
    shield = evaluation.get("shield")
    if isinstance(shield, dict) and "from" in shield:
        evaluation["shield"] = {**shield, "from": convert(shield["from"], directory)}
    return evaluation


def _joined(path: str, directory: Path) -> str:
    """A path written relative to `directory`, as seen from here (an absolute one as it is)."""
    return os.path.normpath(Path(directory) / path)


def precision_results(
    recipe: RecipeSpec, requests: list[RunRequest], budget: BudgetDir
) -> dict[str, list[dict[str, float | None] | None]]:
    """Each dynamic-shield row's shield precision per seed; cached as small JSON files."""
    from dsmarl.training import evaluate_run
    from dsmarl.training.methods import method_class

    if not recipe.precision_steps:
        return {}
    results: dict[str, list[dict[str, float | None] | None]] = {}
    for request in requests:
        run = RunDir(request.run_dir)
        spec = request.spec or run.spec_or_none()  # `dsmarl report` knows only the paths
        if spec is not None and not method_class(spec).dynamic:
            continue
        entry = None  # a missing run keeps its seed's place (its row's other runs may have one)
        if spec is not None and run.status() == "finished":
            cache = budget.precision_cache(request.run_dir.name, recipe.precision_steps)
            if not cache.exists():
                evaluation = evaluate_run(request.run_dir, precision_steps=recipe.precision_steps)
                budget.write_cache(cache, evaluation["shield_precision"])
            counts = read_json(cache)
            entry = {k: v["precision"] for k, v in counts.items() if isinstance(v, dict)}
        results.setdefault(request.label, []).append(entry)
    # A row none of whose runs measured one (no dynamic shield, or none finished) has none.
    return {label: entries for label, entries in results.items() if any(entries)}
