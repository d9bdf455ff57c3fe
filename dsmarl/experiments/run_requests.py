"""A recipe at a budget, expanded into run requests: one per (row, seed)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from dsmarl.experiments.budget_dir import BudgetDir
from dsmarl.experiments.recipe import RecipeSpec, spec_path
from dsmarl.spec import ExperimentSpec, SpecError, SpecIssue
from dsmarl.spec.experiment import file_name_problem
from dsmarl.training import prepare_spec
from dsmarl.training.run_dir import RunDir, run_dir_name


@dataclass(frozen=True)
class RunRequest:
    label: str
    seed: int
    spec: ExperimentSpec
    run_dir: Path
    device: str = "cpu"  # the torch device the run trains on (no part of its experiment)


def slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def choose_seeds(recipe: RecipeSpec, count: int | None, budget: str | None = None) -> list[int]:
    """The budget's seeds (else the recipe's), or the first `count` of 0, 1, 2, ... beyond them."""
    planned = recipe.budgets[budget].seeds if budget in recipe.budgets else None
    seeds = list(recipe.seeds if planned is None else planned)
    if count is None:
        return seeds
    candidate = 0
    while len(seeds) < count:
        if candidate not in seeds:
            seeds.append(candidate)
        candidate += 1
    return seeds[:count]


def expand(
    recipe: RecipeSpec, recipe_path: Path, budget: str, out: Path, seeds: int | None = None
) -> list[RunRequest]:
    if budget not in recipe.budgets:
        raise SpecError(
            str(recipe_path),
            [
                SpecIssue(
                    None,
                    None,
                    "budgets",
                    f"no budget {budget!r}; the recipe has {', '.join(recipe.budgets)}",
                )
            ],
        )
    _refuse_unsafe_names(recipe, recipe_path, budget)
    plan = recipe.budgets[budget]
    requests = []
    for row in recipe.rows:
        path = spec_path(recipe_path, row)
        for seed in choose_seeds(recipe, seeds, budget):
            spec = prepare_spec(path, seed=seed, episodes_scale=plan.episodes_scale)
            spec = _apply_budget(spec, plan)
            run_dir = BudgetDir.of(out, budget).run_dir(run_dir_name(spec))
            requests.append(RunRequest(row.label, seed, spec, run_dir))
    _refuse_shared_run_dirs(requests)
    return requests


def _refuse_unsafe_names(recipe: RecipeSpec, recipe_path: Path, budget: str) -> None:
    """The recipe's names that become paths (its name, the budget, its figures) stay inside --out."""
    named = [("name", recipe.name), ("budgets", budget)]
    named += [(f"figures[{i}].name", figure.name) for i, figure in enumerate(recipe.figures)]
    issues = [
        SpecIssue(None, None, field, f"{value!r} names a file or directory; {problem}")
        for field, value in named
        if (problem := file_name_problem(value)) is not None
    ]
    if issues:
        raise SpecError(str(recipe_path), issues)


def _refuse_shared_run_dirs(requests: list[RunRequest]) -> None:
    """Two rows whose specs share a name and seed but not the experiment would share a run."""
    first: dict[Path, RunRequest] = {}
    for request in requests:
        other = first.setdefault(request.run_dir, request)
        if other is not request and not other.spec.same_experiment(request.spec):
            raise ValueError(
                f"rows {other.label!r} and {request.label!r} name different experiments "
                f"'{request.spec.name}' (seed {request.seed}), which would share the run "
                f"directory {request.run_dir}; give one of the specs another name"
            )


def refuse_runs_of_other_specs(requests: list[RunRequest]) -> None:
    """ValueError where a request's run directory already holds a run of another spec.

    Without this a finished run made before a default changed would be skipped as done and
    reported as the row's, numbers of a spec the recipe no longer asks for.
    """
    stale = []
    for request in requests:
        run = RunDir(request.run_dir)
        if not run.is_run():
            continue
        try:
            held = run.spec()
        except (SpecError, OSError) as error:
            stale.append(f"{run} (its spec.yaml cannot be read: {str(error).splitlines()[0]})")
            continue
        if not held.same_experiment(request.spec):
            stale.append(f"{run} ({'; '.join(spec_differences(held, request.spec))})")
    if stale:
        raise ValueError(
            "these run directories hold runs of another spec than the recipe's: "
            + ", ".join(stale)
            + "; move them away (or choose another --out) and run again"
        )


def spec_differences(held: ExperimentSpec, wanted: ExperimentSpec, limit: int = 3) -> list[str]:
    """The first `limit` fields whose values differ, as 'field: A there, B in the recipe'."""
    there = _flat(held.numbers_only().model_dump(mode="json"))
    here = _flat(wanted.numbers_only().model_dump(mode="json"))
    keys = [k for k in dict.fromkeys([*there, *here]) if there.get(k) != here.get(k)]
    shown = [f"{k}: {there.get(k)!r} there, {here.get(k)!r} in the recipe" for k in keys[:limit]]
    return shown + ([f"and {len(keys) - limit} more"] if len(keys) > limit else [])


def _flat(value, prefix: str = "") -> dict[str, object]:
    if isinstance(value, dict):
        return {
            k: v for key, item in value.items() for k, v in _flat(item, f"{prefix}{key}.").items()
        }
    if isinstance(value, list):
        return {
            k: v
            for i, item in enumerate(value)
            for k, v in _flat(item, f"{prefix[:-1]}[{i}].").items()
        }
    return {prefix[:-1]: value}


def _apply_budget(spec: ExperimentSpec, plan) -> ExperimentSpec:
    data = spec.model_dump()
    if plan.evaluation_episodes is not None:
        data["evaluation"]["episodes"] = plan.evaluation_episodes
    if plan.periodic_episodes is not None:
        data["evaluation"]["periodic_episodes"] = plan.periodic_episodes
    if plan.num_envs is not None:
        data["env"]["num_envs"] = plan.num_envs
    if plan.warmup is not None:
        data["learner"]["warmup"] = plan.warmup
    if plan.keep_final_checkpoint is not None:
        data["logging"]["keep_final_checkpoint"] = plan.keep_final_checkpoint
    return ExperimentSpec.model_validate(data)
