"""Validation's probe of a PettingZoo task (design §15): resolve its factory, build the
environment once and play one episode of sampled actions, checking that it can be a task (1-D
Box spaces of one shape per agent, every agent present from reset to the episode's end, an
action map that can drive it, observation slices that fit). `pettingzoo_env` turns a finding
into an error naming the field.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dsmarl.spec.errors import located
from dsmarl.spec.plugins import import_file

PROBE_STEPS = 10_000  # validation checks at most this many steps of its one episode


@dataclass(frozen=True)
class TaskShape:
    """What validation learnt by building the environment once."""

    agents: tuple[str, ...]
    obs_dim: int
    action_shape: tuple[int, ...]
    probe_steps: int  # length of the probe episode (PROBE_STEPS if it had not ended)


class ProbeError(Exception):
    """A probe finding, with the field of `env` it is about."""

    def __init__(self, field: tuple, message: str) -> None:
        super().__init__(message)
        self.field = field
        self.message = message


# ------------------------------------------------------------------------------- the factory


def resolve_factory(target: str) -> Callable[..., Any]:
    """The callable `module:callable` or `path/file.py:callable` names (a loaded spec's file
    paths are absolute; a relative one resolves against the working directory)."""
    where, sep, name = target.rpartition(":")
    if not sep or not where or not name:
        raise ProbeError(
            ("factory",), f"factory {target!r} must read module:callable or path/file.py:callable"
        )
    try:
        if where.endswith(".py"):
            # one module per file and content, as for plugins: a file that is both the
            # factory and a plugin runs once
            module = import_file(Path(where).resolve())
        else:
            module = importlib.import_module(where)
    except Exception as error:  # the module's own error is the user's to see
        raise ProbeError(("factory",), f"cannot import {where!r}: {error}") from None
    function = getattr(module, name, None)
    if not callable(function):
        raise ProbeError(("factory",), f"{where!r} has no callable {name!r}")
    return function


# ------------------------------------------------------------------------------ the probe

_PROBED: dict[tuple, TaskShape] = {}


def probe_task(factory: str, kwargs: Mapping[str, Any], action_map: Any) -> TaskShape:
    """Build the environment once and check it can be a task (cached per factory and kwargs)."""
    key = (factory, json.dumps(kwargs, sort_keys=True, default=repr), id(action_map))
    if key not in _PROBED:
        _PROBED[key] = _probe(factory, kwargs, action_map)
    return _PROBED[key]


def _probe(factory: str, kwargs: Mapping[str, Any], action_map: Any) -> TaskShape:
    function = resolve_factory(factory)
    try:
        env = function(**kwargs)
    except Exception as error:
        raise ProbeError(
            ("kwargs",), f"{factory}(**kwargs) failed: {type(error).__name__}: {error}"
        ) from None
    try:
        return _check_env(env, factory, action_map)
    finally:
        close = getattr(env, "close", None)
        if callable(close):
            close()


def _check_env(env: Any, factory: str, action_map: Any) -> TaskShape:
    from pettingzoo import ParallelEnv

    if not isinstance(env, ParallelEnv):
        raise ProbeError(
            ("factory",),
            f"{factory} returned {type(env).__name__}, not a PettingZoo ParallelEnv (an AEC "
            "environment converts with pettingzoo.utils.conversions.aec_to_parallel)",
        )
    agents = tuple(env.possible_agents)
    if not agents:
        raise ProbeError(("factory",), f"{factory} has no possible_agents")
    obs_shapes, action_shapes = set(), set()
    for agent in agents:
        for what, space, shapes in (
            ("observation", env.observation_space(agent), obs_shapes),
            ("action", env.action_space(agent), action_shapes),
        ):
            problem = box_space_problem(agent, what, space)
            if problem is not None:
                raise ProbeError(("factory",), problem)
            shapes.add(space.shape)
        why = action_map.mismatch(env.action_space(agent))
        if why is not None:
            raise ProbeError(
                ("action_map",), f"the action map cannot drive {agent}'s actions: {why}"
            )
    for what, shapes in (("observation", obs_shapes), ("action", action_shapes)):
        if len(shapes) > 1:
            raise ProbeError(
                ("factory",),
                f"the agents' {what} spaces have different shapes {sorted(shapes)}; a "
                "PettingZoo task needs one shape for every agent",
            )
    steps = _play_one_episode(env, agents)
    return TaskShape(agents, obs_shapes.pop()[0], action_shapes.pop(), steps)


def box_space_problem(agent: str, what: str, space: Any) -> str | None:
    """Why `space`, agent's observation or action space, cannot be a task's (None: it can):
    both routes (a spec's probe, ShieldedParallelEnv from Python) say it in these words."""
    from gymnasium.spaces import Box

    if isinstance(space, Box) and len(space.shape) == 1:
        return None
    return (
        f"the {what} space of {agent} is {space}; a PettingZoo task needs 1-D Box {what} "
        "spaces (for MPE, pass continuous_actions: true)"
    )


def _play_one_episode(env: Any, agents: tuple[str, ...]) -> int:
    """Sampled actions until the episode ends; every agent must stay until it does."""
    everyone = set(agents)
    observations, _ = env.reset(seed=0)
    for index, agent in enumerate(agents):
        env.action_space(agent).seed(index)
    if set(env.agents) != everyone or not everyone <= set(observations):
        raise ProbeError(
            ("factory",), "after reset, env.agents and the observations must hold every agent"
        )
    for step in range(1, PROBE_STEPS + 1):
        actions = {agent: env.action_space(agent).sample() for agent in agents}
        observations, _, terminated, truncated, _ = env.step(actions)
        ended = {a for a in agents if terminated.get(a, False) or truncated.get(a, False)}
        missing = sorted(everyone - set(observations))
        if missing:
            raise ProbeError(
                ("factory",),
                f"step {step} returned no observation for {', '.join(missing)}; a PettingZoo "
                "task needs every agent alive for the whole episode",
            )
        if ended and ended != everyone:
            raise ProbeError(
                ("factory",),
                f"{', '.join(sorted(ended))} left the episode at step {step} while "
                f"{', '.join(sorted(everyone - ended))} went on; a PettingZoo task needs every "
                "agent alive for the whole episode",
            )
        if set(env.agents) != (set() if ended else everyone):
            raise ProbeError(
                ("factory",),
                f"env.agents changed at step {step} to {sorted(env.agents)}; a PettingZoo task "
                "needs every agent alive for the whole episode",
            )
        if ended:
            return step
    return PROBE_STEPS


def check_slices(
    observation: Mapping[str, tuple[int, int]], task: TaskShape, dims: int = 2
) -> None:
    """The slices lie in the observation; velocity, position and others hold `dims` numbers per
    vector (the size of the force, A: the motion the metrics predict is A-dimensional)."""
    width = {"velocity": dims, "position": dims, "others": dims * (len(task.agents) - 1)}
    for name, (start, stop) in observation.items():
        if not 0 <= start < stop <= task.obs_dim:
            raise located(
                ("observation", name),
                f"slice [{start}, {stop}) must lie within the observation [0, {task.obs_dim}) "
                "and hold at least one entry",
            )
        if name in width and stop - start != width[name]:
            raise located(
                ("observation", name),
                f"{name} must hold {width[name]} entries with {len(task.agents)} agents, "
                f"[{start}, {stop}) holds {stop - start}",
            )
