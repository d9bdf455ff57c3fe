"""`ShieldedParallelEnv`: the dynamic shield around any PettingZoo task, itself a ParallelEnv
(design §15).

    from mpe2 import simple_spread_v4
    from dsmarl.shield import ShieldedParallelEnv

    env = ShieldedParallelEnv(
        simple_spread_v4.parallel_env(N=3, max_cycles=25, continuous_actions=True),
        "specs/mpe-spread/ds-maddpg.yaml",
    )
    observations, infos = env.reset(seed=0)
    observations, rewards, terminations, truncations, infos = env.step(actions)
    infos["agent_0"]["shield"]  # {"overridden": bool, "unsafe": ("cross",), "terminated": bool}

Each step converts the agents' proposed actions to forces (the task's action map), judges them
with the spec's categories at the current thresholds (`DynamicShield`) and then

- intervene (default): every agent judged unsafe applies the backup policy's force, written in
  the environment's action encoding; every other agent's action reaches the environment as it
  was given (the very object), so a shielded trajectory equals the raw one until the shield acts;
- terminate: if any agent is judged unsafe the episode ends before the actions are applied:
  every agent is terminated, with reward -shield.termination_penalty, and the observations are
  those the actions were proposed from.

With `adapt=True` the thresholds follow Eq. (1) over windows of `shield.window` finished
episodes, counting each category's real unsafety events from the task's outcome function (a
`ThresholdController`, as in training); an episode cut short by `reset` is not counted.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from pettingzoo import ParallelEnv

from dsmarl.core.rules import check_band
from dsmarl.shield.dynamic import DynamicShield
from dsmarl.shield.thresholds import ThresholdController, WindowUpdate
from dsmarl.spec import ExperimentSpec, load_spec

__all__ = ["ShieldedParallelEnv"]

SHIELD_INFO = "shield"  # the key of the shield's report in each agent's info dict


class ShieldedParallelEnv(ParallelEnv):
    """A PettingZoo ParallelEnv that applies a spec's dynamic shield to another one's steps."""

    def __init__(
        self,
        env: ParallelEnv,
        spec: str | Path | ExperimentSpec,
        *,
        mode: str = "intervene",
        adapt: bool = False,
        band: tuple[float, float] | None = None,
        thresholds: Mapping[str, float] | None = None,
    ) -> None:
        """env: the environment to shield, the task the spec's `env` describes.
        spec: a spec file or a loaded spec, with `shield.kind: dynamic` and a PettingZoo task.
        mode: intervene or terminate.
        adapt: update the thresholds by Eq. (1) after every `shield.window` finished episodes,
            with `band` (lower, upper) or else the band of the spec's first phase in `mode`.
        thresholds: start from these thresholds (by category name) instead of the spec's
            initial ones, e.g. a trained run's final thresholds.
        """
        self.spec = spec if isinstance(spec, ExperimentSpec) else load_spec(spec)
        task = self.spec.env
        if getattr(task, "kind", "flocking") != "pettingzoo":
            raise ValueError("the spec's env is the flocking task; name a PettingZoo task")
        if self.spec.shield.kind != "dynamic":
            raise ValueError(
                f"the spec's shield is {self.spec.shield.kind!r}; ShieldedParallelEnv applies a "
                "dynamic shield (shield.kind: dynamic)"
            )
        if mode not in ("intervene", "terminate"):
            raise ValueError(f"mode must be 'intervene' or 'terminate', got {mode!r}")
        _check_matches(env, task)
        self.env = env
        self.task = task
        self.mode = mode
        self.shield = DynamicShield.from_spec(self.spec.shield, task)
        self.action_map = task.action_map_object()
        self.controller = _controller(self.spec.shield, thresholds)
        self.band = _band(self.spec, mode, band) if adapt else None
        self.adapt = adapt
        self.possible_agents = list(env.possible_agents)
        self.observation_spaces = {a: env.observation_space(a) for a in self.possible_agents}
        self.action_spaces = {a: env.action_space(a) for a in self.possible_agents}
        self.metadata = {**getattr(env, "metadata", {}), "name": _name(env)}
        self.render_mode = getattr(env, "render_mode", None)
        self._names = self.shield.names
        self._events = [c.event for c in self.spec.shield.categories]
        self._observations: np.ndarray | None = None  # (1, n, D) the last observations
        self._last_returned: dict[str, Any] = {}
        self._episode_unsafe = np.zeros(len(self._names), dtype=bool)
        self._ended_by_shield = False
        self._thresholds = self.controller.thresholds

    # -- the ParallelEnv interface ----------------------------------------------------------
    @property
    def agents(self) -> list[str]:
        return [] if self._ended_by_shield else self.env.agents

    @agents.setter
    def agents(self, value: list[str]) -> None:
        pass  # ParallelEnv's own code may assign it; the wrapped environment owns the list

    def observation_space(self, agent: str) -> Any:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> Any:
        return self.action_spaces[agent]

    @property
    def unwrapped(self) -> Any:
        return self.env.unwrapped

    def reset(self, seed: int | None = None, options: dict | None = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        self._observations = self._stack(observations)
        self._last_returned = observations
        self._episode_unsafe[:] = False
        self._ended_by_shield = False
        return observations, infos

    def step(self, actions: dict[str, Any]):
        if self._observations is None:
            raise RuntimeError("call reset() before step()")
        live = self.agents
        missing = [a for a in live if a not in actions]
        if missing:
            raise ValueError(f"no action for {', '.join(missing)}; the shield judges every agent")
        agents = self.possible_agents
        if len(live) == len(agents):
            proposed = np.array([[actions[a] for a in agents]])
        else:  # finished agents propose the zero force
            proposed = np.array([self._proposal(actions, a) for a in agents])[None]
        forces = self.action_map.to_force(proposed)
        decision = self.shield.apply(self._observations, forces, self._thresholds, self.mode)
        if decision.terminate[0]:
            return self._terminate(live, decision.unsafe[0])
        applied = dict(actions)
        overridden = decision.overridden[0]
        if overridden.any():
            backup = self.action_map.to_action(decision.actions[0])
            for i in np.flatnonzero(overridden):
                agent = agents[i]
                applied[agent] = backup[i].astype(self.action_spaces[agent].dtype)
        observations, rewards, terminations, truncations, infos = self.env.step(applied)
        before = self._observations
        self._observations = self._stack(observations)
        self._last_returned = observations
        flags, judged = overridden.tolist(), decision.unsafe[0].tolist()
        infos = {
            agent: {**infos[agent], SHIELD_INFO: self._report(flags[i], judged[i])}
            for i, agent in enumerate(agents)
            if agent in infos
        }
        if self.adapt:
            self._count(before, infos, terminations, truncations)
        return observations, rewards, terminations, truncations, infos

    def render(self) -> Any:
        return self.env.render()

    def state(self) -> np.ndarray:
        return self.env.state()

    def close(self) -> None:
        self.env.close()

    # -- the shield's state -----------------------------------------------------------------
    @property
    def thresholds(self) -> dict[str, float]:
        """The current threshold of every category."""
        return {name: float(t) for name, t in zip(self._names, self._thresholds, strict=True)}

    @property
    def updates(self) -> list[WindowUpdate]:
        """Every window closed so far (with adapt=True), oldest first."""
        return self.controller.updates

    # -- inside -----------------------------------------------------------------------------
    def _stack(self, observations: Mapping[str, Any]) -> np.ndarray:
        """(1, n, D) float64, a fresh array (the one before a step stays valid after it)."""
        return np.array([[observations[a] for a in self.possible_agents]], dtype=np.float64)

    def _proposal(self, actions: Mapping[str, Any], agent: str) -> Any:
        if agent in actions:
            return actions[agent]
        # A finished agent's stand-in (never applied): the zero force.
        return self.action_map.to_action(np.zeros(2)).astype(self.action_spaces[agent].dtype)

    def _report(self, overridden: bool, unsafe: list[bool], terminated: bool = False) -> dict:
        judged = ()
        if True in unsafe:
            judged = tuple(name for name, flag in zip(self._names, unsafe, strict=True) if flag)
        return {"overridden": overridden, "unsafe": judged, "terminated": terminated}

    def _terminate(self, live: list[str], unsafe: np.ndarray):
        """Terminate mode: the episode ends before the unsafe actions are applied."""
        self._ended_by_shield = True
        agents = self.possible_agents
        penalty = -float(self.spec.shield.termination_penalty)
        judged = unsafe.tolist()
        infos = {a: {SHIELD_INFO: self._report(False, judged[agents.index(a)], True)} for a in live}
        if self.adapt:
            self._record_episode()
        return (
            {a: self._last_returned[a] for a in live},
            {a: penalty for a in live},
            {a: True for a in live},
            {a: False for a in live},
            infos,
        )

    def _count(self, before: np.ndarray, infos, terminations, truncations) -> None:
        outcomes = self.task.step_outcomes(before, self._observations, [infos])
        for c, event in enumerate(self._events):
            self._episode_unsafe[c] |= bool(outcomes.events[event][0].any())
        ended = [a for a in infos if terminations.get(a) or truncations.get(a)]
        if ended and not self.env.agents:
            self._record_episode()

    def _record_episode(self) -> None:
        lower, upper = self.band  # type: ignore[misc]
        self.controller.record(self._episode_unsafe[None].copy(), lower, upper)
        self._thresholds = self.controller.thresholds
        self._episode_unsafe[:] = False


def _check_matches(env: ParallelEnv, task: Any) -> None:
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


def _controller(shield_spec: Any, thresholds: Mapping[str, float] | None) -> ThresholdController:
    controller = ThresholdController.from_spec(shield_spec)
    if not thresholds:
        return controller
    unknown = sorted(set(thresholds) - set(controller.names))
    if unknown:
        raise ValueError(
            f"no category {', '.join(unknown)}; the spec's are {', '.join(controller.names)}"
        )
    categories = shield_spec.categories
    return ThresholdController(
        names=controller.names,
        initial=[thresholds.get(c.name, c.threshold.initial) for c in categories],
        delta=controller.delta,
        window=controller.window,
        minimum=controller.minimum,
        maximum=controller.maximum,
    )


def _band(spec: ExperimentSpec, mode: str, band: tuple[float, float] | None) -> tuple[float, float]:
    if band is not None:
        lower, upper = (float(edge) for edge in band)
        check_band(lower, upper)
        return lower, upper
    for phase in spec.schedule:
        if phase.mode == mode and phase.band is not None:
            return float(phase.band.lower), float(phase.band.upper)
    raise ValueError(
        f"adapt=True needs a band: the spec has no {mode} phase with one; pass band=(lower, upper)"
    )


def _name(env: Any) -> str:
    name = getattr(env, "metadata", {}).get("name", type(env).__name__)
    return f"shielded_{name}"
