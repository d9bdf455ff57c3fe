"""What a `ShieldedParallelEnv` is made of, from a spec or from Python arguments: both paths end
in the same `ShieldParts` (categories, backup, context, action map, outcome function, window)."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dsmarl.core.layout import SliceLayout
from dsmarl.core.registry import action_maps, backup_policies
from dsmarl.core.rules import check_band
from dsmarl.shield.category import Category
from dsmarl.shield.prior_knowledge import ShieldContext
from dsmarl.shield.thresholds import ThresholdController
from dsmarl.spec.pettingzoo_probe import box_space_problem
from dsmarl.spec.shield import BackupSpec

# outcomes(observations (B, n, D), next_observations (B, n, D), infos, layout) -> StepOutcomes
Outcomes = Callable[[np.ndarray, np.ndarray, Sequence[Mapping], Any], Any]


@dataclass(frozen=True)
class ShieldParts:
    """What a shield is made of, from a spec or from Python."""

    categories: tuple[Category, ...]
    backup: Callable
    backup_settings: Any
    context: ShieldContext
    action_map: Any
    outcomes: Callable[[np.ndarray, np.ndarray, list], Any] | None  # (before, after, infos)
    window: int
    termination_penalty: float
    bands: Mapping[str, tuple[float, float]]  # a default band per mode


def parts_from_spec(env: Any, spec: Any) -> ShieldParts:
    task = spec.env
    if getattr(task, "kind", "flocking") != "pettingzoo":
        raise ValueError("the spec's env is the flocking task; name a PettingZoo task")
    if spec.shield.kind != "dynamic":
        raise ValueError(
            f"the spec's shield is {spec.shield.kind!r}; ShieldedParallelEnv applies a "
            "dynamic shield (shield.kind: dynamic)"
        )
    check_matches(env, task)
    bands: dict[str, tuple[float, float]] = {}
    for phase in spec.schedule:
        if phase.band is not None:
            bands.setdefault(phase.mode, (float(phase.band.lower), float(phase.band.upper)))
    return ShieldParts(
        categories=tuple(
            Category.from_spec(c, floor)
            for c, floor in zip(spec.shield.categories, spec.threshold_floors(), strict=True)
        ),
        backup=backup_policies.get(spec.shield.backup.policy),
        backup_settings=spec.shield.backup,
        context=ShieldContext.from_env_spec(task),
        action_map=task.action_map_object(),
        outcomes=task.step_outcomes,
        window=spec.shield.window,
        termination_penalty=spec.shield.termination_penalty,
        bands=bands,
    )


def parts_from_python(
    env: Any, categories, backup, backup_settings, observation, constants, motion,
    action_map, outcomes, window, termination_penalty,
) -> ShieldParts:  # fmt: skip
    if not categories:
        raise ValueError("a shield needs categories=[Category(name, metric, threshold), ...]")
    if any(not isinstance(c, Category) for c in categories):
        raise TypeError("categories must be dsmarl.shield.Category objects")
    if backup is None:
        raise ValueError("a shield needs backup=: a callable (observations, context, settings)")
    backup = backup_policies.get(backup) if isinstance(backup, str) else backup
    action_map = action_maps.get(action_map) if isinstance(action_map, str) else action_map
    agents = list(env.possible_agents)
    space = env.action_space(agents[0])
    for agent in agents:
        for what, agent_space in (("observation", env.observation_space(agent)),
                                  ("action", env.action_space(agent))):  # fmt: skip
            problem = box_space_problem(agent, what, agent_space)
            if problem is not None:
                raise ValueError(problem)
        why = action_map.mismatch(env.action_space(agent))
        if why is not None:
            raise ValueError(f"the action map cannot drive {agent}'s actions: {why}")
    obs_dim = int(np.prod(env.observation_space(agents[0]).shape))
    layout = SliceLayout.of(len(agents), obs_dim, dict(observation or {}), constants)
    bound = float(action_map.force_bound)
    model = {
        k: math.inf if k == "max_speed" and v is None else v for k, v in (motion or {}).items()
    }
    context = ShieldContext(
        layout, **model, action_low=-bound, action_high=bound,
        action_dim=action_map.force_dim_for(tuple(space.shape)),
    )  # fmt: skip

    def task_outcomes(before, after, infos):
        return outcomes(before, after, infos, layout)

    return ShieldParts(
        categories=tuple(categories),
        backup=backup,
        backup_settings=backup_spec_of(backup, backup_settings),
        context=context,
        action_map=action_map,
        outcomes=None if outcomes is None else task_outcomes,
        window=int(window),
        termination_penalty=float(termination_penalty),
        bands={},
    )


def backup_spec_of(backup: Callable, settings: Any) -> BackupSpec:
    """The `settings` a backup receives, the same kind of object on both routes: a spec's
    `shield.backup` (a BackupSpec); from Python, `backup_settings` given as a BackupSpec as it
    is, or as a mapping of numbers as its `options`."""
    if isinstance(settings, BackupSpec):
        return settings
    if settings is not None and not isinstance(settings, Mapping):
        raise TypeError(
            f"backup_settings must be a mapping of names to numbers (the backup reads them as "
            f"settings.options) or a BackupSpec, got {type(settings).__name__}"
        )
    name = getattr(backup, "__name__", "backup")
    return BackupSpec.model_construct(policy=name, options=dict(settings or {}))


def check_matches(env: Any, task: Any) -> None:
    """The environment must be the task the spec describes (the agents, the spaces' shapes)."""
    agents = tuple(env.possible_agents)
    if agents != task.task.agents:
        raise ValueError(
            f"the environment's agents {list(agents)} are not the spec's task's "
            f"{list(task.task.agents)}"
        )
    for agent in agents:
        observation = tuple(env.observation_space(agent).shape)
        action = tuple(env.action_space(agent).shape)
        if observation != (task.obs_dim,) or action != task.task.action_shape:
            raise ValueError(
                f"{agent} observes {observation} and acts {action}; the spec's task observes "
                f"{(task.obs_dim,)} and acts {task.task.action_shape}"
            )


def controller_for(
    categories: Sequence[Category], window: int, thresholds: Mapping[str, float] | None
) -> ThresholdController:
    names = [c.name for c in categories]
    unknown = sorted(set(thresholds or {}) - set(names))
    if unknown:
        raise ValueError(f"no category {', '.join(unknown)}; the shield's are {', '.join(names)}")
    start = dict(thresholds or {})
    return ThresholdController(
        names=names,
        initial=[float(start.get(c.name, c.threshold)) for c in categories],
        delta=[c.delta for c in categories],
        window=window,
        minimum=[c.minimum for c in categories],
        maximum=[c.maximum for c in categories],
        on_grid=[c.on_grid for c in categories],
    )


def band_for(
    bands: Mapping[str, tuple[float, float]], mode: str, band: tuple[float, float] | None
) -> tuple[float, float]:
    if band is None:
        band = bands.get(mode)
        if band is None:
            raise ValueError(
                f"adapt=True needs a band: pass band=(lower, upper) (a spec gives its first "
                f"{mode} phase's)"
            )
    lower, upper = (float(edge) for edge in band)
    check_band(lower, upper)
    return lower, upper
