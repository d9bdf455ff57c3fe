"""A recipe at a budget, expanded into run requests: one per (row, seed)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from dsmarl.experiments.recipe import RecipeSpec, spec_path
from dsmarl.spec import ExperimentSpec, SpecError, SpecIssue
from dsmarl.training import prepare_spec


@dataclass(frozen=True)
class RunRequest:
    label: str
    seed: int
    spec: ExperimentSpec
    run_dir: Path


def slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def choose_seeds(recipe: RecipeSpec, count: int | None) -> list[int]:
    """The recipe's seeds, or the first `count` of 0, 1, 2, ... beyond them."""
    if count is None:
        return list(recipe.seeds)
    seeds = list(recipe.seeds)
    candidate = 0
    while len(seeds) < count:
        if candidate not in seeds:
            seeds.append(candidate)
        candidate += 1
    return seeds[:count]


def budget_dir(out: Path, budget: str) -> Path:
    return Path(out) / budget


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
    plan = recipe.budgets[budget]
    requests = []
    for row in recipe.rows:
        path = spec_path(recipe_path, row)
        for seed in choose_seeds(recipe, seeds):
            spec = prepare_spec(path, seed=seed, episodes_scale=plan.episodes_scale)
            spec = _apply_budget(spec, plan)
            run_dir = budget_dir(out, budget) / f"{path.stem}-s{seed}"
            requests.append(RunRequest(row.label, seed, spec, run_dir))
    return requests


def _apply_budget(spec: ExperimentSpec, plan) -> ExperimentSpec:
    data = spec.model_dump()
    if plan.evaluation_episodes is not None:
        data["evaluation"]["episodes"] = plan.evaluation_episodes
    if plan.num_envs is not None:
        data["env"]["num_envs"] = plan.num_envs
    if plan.warmup is not None:
        data["learner"]["warmup"] = plan.warmup
    if plan.keep_final_checkpoint is not None:
        data["logging"]["keep_final_checkpoint"] = plan.keep_final_checkpoint
    return ExperimentSpec.model_validate(data)
