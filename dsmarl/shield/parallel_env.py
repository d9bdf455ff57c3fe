"""`ShieldedParallelEnv`: the dynamic shield around any PettingZoo task, itself a ParallelEnv
(design §15). Built in Python from plain callables and numbers, over an environment one holds:

    from dsmarl.shield import Category, ShieldedParallelEnv

    env = ShieldedParallelEnv(
        KeepOutEnv(),                                   # any ParallelEnv with Box actions
        categories=[Category("zone", zone_clearance, threshold=0.1)],
        backup=zone_escape,
        observation={"velocity": (0, 3), "position": (3, 6), "zone": (6, 9)},
        constants={"zone_radius": 0.5},
        motion={"dt": 0.1, "damping": 0.25, "sensitivity": 3.0, "mass": 1.0, "max_speed": 1.0},
        outcomes=keepout_outcomes, adapt=True, band=(0.03, 0.06), window=50,
    )

or from a spec whose `env` describes the task (the YAML path builds the same objects):

    env = ShieldedParallelEnv(KeepOutEnv(), "examples/keepout/ds-maddpg-keepout.yaml")
    observations, infos = env.reset(seed=0)
    observations, rewards, terminations, truncations, infos = env.step(actions)
    infos["agent_0"]["shield_overridden"]  # bool; also shield_terminated, shield_unsafe_zone

Each step converts the agents' proposed actions to forces (the task's action map), judges them
with the categories at the current thresholds (`DynamicShield.apply`, the trainer's own
shield step) and then

- intervene (default): every agent judged unsafe applies the backup policy's force, written in
  the environment's action encoding; every other agent's action reaches the environment as it
  was given (the very object), so a shielded trajectory equals the raw one until the shield acts;
- terminate: if any agent is judged unsafe the episode ends before the actions are applied:
  every agent is terminated, with reward -termination_penalty, and the observations (and the
  environment's own infos) are those the actions were proposed from.

The wrapped environment's infos are kept in every mode, and each agent's carries the shield's
report as flat, typed entries, the same keys at reset and at every step (so that a library that
builds a spec from the first infos, TorchRL's PettingZooWrapper, carries them): `shield_overridden`
(its action was replaced by the backup's), `shield_terminated` (the shield ended the episode) and,
per category m, `shield_unsafe_<m>` (judged unsafe by threshold), each a bool. With `adapt=True` the thresholds follow Eq. (1) over windows of `window` finished
episodes, counting each category's real unsafety events from the task's outcome function
(`ThresholdController.record`, as in training); an episode cut short by `reset` is not counted.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from pettingzoo import ParallelEnv

from dsmarl.shield.category import Category
from dsmarl.shield.dynamic import DynamicShield
from dsmarl.shield.parallel_parts import (
    Outcomes,
    band_for,
    controller_for,
    parts_from_python,
    parts_from_spec,
)
from dsmarl.shield.thresholds import WindowUpdate
from dsmarl.spec import ExperimentSpec, load_spec

__all__ = ["ShieldedParallelEnv"]


class ShieldedParallelEnv(ParallelEnv):
    """A PettingZoo ParallelEnv that applies a dynamic shield to another one's steps."""

    def __init__(
        self,
        env: ParallelEnv,
        spec: str | Path | ExperimentSpec | None = None,
        *,
        categories: Sequence[Category] | None = None,
        backup: Callable | str | None = None,
        backup_settings: Any = None,
        observation: Mapping[str, tuple[int, int]] | None = None,
        constants: Mapping[str, float] | None = None,
        motion: Mapping[str, float] | None = None,
        action_map: Any = "force",
        outcomes: Outcomes | None = None,
        window: int = 500,
        termination_penalty: float = 0.0,
        mode: str = "intervene",
        adapt: bool = False,
        band: tuple[float, float] | None = None,
        thresholds: Mapping[str, float] | None = None,
    ) -> None:
        """env: the environment to shield.
        spec: a spec file or a loaded spec (`shield.kind: dynamic`, a PettingZoo task `env`);
            or, instead, the shield's parts, each the spec field of the same name:
        categories: `Category(name, metric, threshold, ...)` objects (shield.categories).
        backup: the backup policy, a callable (observations, context, settings) -> (B, n, A)
            or a registered name; backup_settings: its `settings` argument (shield.backup).
        observation, constants, motion: the task's named observation slices, its constants
            and its motion model (dt, damping, sensitivity, mass, max_speed), which metrics and
            backups read through their context (env.observation, env.constants, env.motion).
        action_map: an `ActionMap` or a registered name (env.action_map; force: the identity).
        outcomes: the task's outcome function (env.outcomes), needed with adapt=True.
        window, termination_penalty: shield.window and shield.termination_penalty.
        mode: intervene or terminate.
        adapt: update the thresholds by Eq. (1) after every `window` finished episodes, with
            `band` (lower, upper) or else the band of the spec's first phase in `mode`.
        thresholds: start from these thresholds (by category name) instead of the initial
            ones, e.g. a trained run's final thresholds.
        """
        if mode not in ("intervene", "terminate"):
            raise ValueError(f"mode must be 'intervene' or 'terminate', got {mode!r}")
        if spec is not None:
            given = [
                name
                for name, value in (
                    ("categories", categories), ("backup", backup),
                    ("backup_settings", backup_settings), ("observation", observation),
                    ("constants", constants), ("motion", motion), ("outcomes", outcomes),
                )
                if value is not None
            ]  # fmt: skip
            if given:
                raise ValueError(
                    f"give a spec or the shield's parts, not both (also given: {', '.join(given)})"
                )
            self.spec = spec if isinstance(spec, ExperimentSpec) else load_spec(spec)
            parts = parts_from_spec(env, self.spec)
        else:
            self.spec = None
            parts = parts_from_python(
                env, categories, backup, backup_settings, observation, constants, motion,
                action_map, outcomes, window, termination_penalty,
            )  # fmt: skip
        self.env = env
        self.mode = mode
        self.categories = parts.categories
        self.shield = DynamicShield(
            [(c.name, c.metric) for c in parts.categories], parts.backup, parts.backup_settings,
            parts.context, events=[c.counted_event for c in parts.categories],
        )  # fmt: skip
        self.action_map = parts.action_map
        self.controller = controller_for(parts.categories, parts.window, thresholds)
        self.termination_penalty = float(parts.termination_penalty)
        self._outcomes = parts.outcomes
        if adapt and parts.outcomes is None:
            raise ValueError("adapt=True counts the task's unsafety events: pass outcomes=")
        self.band = band_for(parts.bands, mode, band) if adapt else None
        self.adapt = adapt
        self.possible_agents = list(env.possible_agents)
        self.observation_spaces = {a: env.observation_space(a) for a in self.possible_agents}
        self.action_spaces = {a: env.action_space(a) for a in self.possible_agents}
        self.metadata = {**getattr(env, "metadata", {}), "name": _name(env)}
        self.render_mode = getattr(env, "render_mode", None)
        self._names = self.shield.names
        self._events = list(self.shield.events)
        self._observations: np.ndarray | None = None  # (1, n, D) the last observations
        self._last_returned: dict[str, Any] = {}
        self._last_infos: dict[str, Any] = {}
        self._episode_unsafe = np.zeros(len(self._names), dtype=bool)
        self._ended_by_shield = False
        self._thresholds = self.controller.thresholds
        self.overridden_actions = 0  # agent-steps whose action the backup replaced, so far
        self.terminations = 0  # episodes the shield ended, so far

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
        self._last_infos = infos
        self._episode_unsafe[:] = False
        self._ended_by_shield = False
        nothing = self._report(False, [False] * len(self._names))
        return observations, {a: {**infos.get(a, {}), **nothing} for a in observations}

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
            self.terminations += 1
            return self._terminate(live, decision.unsafe[0])
        applied = dict(actions)
        overridden = decision.overridden[0]
        self.overridden_actions += int(overridden.sum())
        if overridden.any():
            backup = self.action_map.to_action(decision.actions[0])
            for i in np.flatnonzero(overridden):
                agent = agents[i]
                applied[agent] = backup[i].astype(self.action_spaces[agent].dtype)
        observations, rewards, terminations, truncations, infos = self.env.step(applied)
        before = self._observations
        self._observations = self._stack(observations)
        self._last_returned = observations
        self._last_infos = infos
        flags, judged = overridden.tolist(), decision.unsafe[0].tolist()
        infos = {
            agent: {**infos[agent], **self._report(flags[i], judged[i])}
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
        zero = np.zeros(self.shield.context.action_dim)
        return self.action_map.to_action(zero).astype(self.action_spaces[agent].dtype)

    def _report(self, overridden: bool, unsafe: list[bool], terminated: bool = False) -> dict:
        """One agent's flat report: plain bools, the same keys whatever happened."""
        report = {"shield_overridden": bool(overridden), "shield_terminated": bool(terminated)}
        for name, flag in zip(self._names, unsafe, strict=True):
            report[f"shield_unsafe_{name}"] = bool(flag)
        return report

    def _terminate(self, live: list[str], unsafe: np.ndarray):
        """Terminate mode: the episode ends before the unsafe actions are applied."""
        self._ended_by_shield = True
        agents = self.possible_agents
        penalty = -self.termination_penalty
        judged = unsafe.tolist()
        infos = {
            a: {
                **self._last_infos.get(a, {}),
                **self._report(False, judged[agents.index(a)], True),
            }
            for a in live
        }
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
        outcomes = self._outcomes(before, self._observations, [infos])  # type: ignore[misc]
        for c, event in enumerate(self._events):
            if event not in outcomes.events:
                raise KeyError(
                    f"category {self._names[c]!r} counts the event {event!r}, which the outcome "
                    f"function does not report; it reports {', '.join(outcomes.events)}"
                )
            self._episode_unsafe[c] |= bool(outcomes.events[event][0].any())
        ended = [a for a in infos if terminations.get(a) or truncations.get(a)]
        if ended and not self.env.agents:
            self._record_episode()

    def _record_episode(self) -> None:
        lower, upper = self.band  # type: ignore[misc]
        self.controller.record(self._episode_unsafe[None].copy(), lower, upper)
        self._thresholds = self.controller.thresholds
        self._episode_unsafe[:] = False


def _name(env: Any) -> str:
    name = getattr(env, "metadata", {}).get("name", type(env).__name__)
    return f"shielded_{name}"
