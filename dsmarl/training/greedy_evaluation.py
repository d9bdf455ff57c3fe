"""Greedy evaluation of a trained policy, under any execution-time shield or none.

Each of the B evaluation environments plays a fixed quota of episodes, so the result does not
favour short episodes (stopping at the first E finished episodes of B parallel ones would).
The evaluation environments have their own seed stream, so evaluating never disturbs training
and every method is evaluated on the same episodes for the same run seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from dsmarl.envs import make_vec_env
from dsmarl.spec import EnvSpec
from dsmarl.training.rates import episode_rates, episode_record

MAX_EVAL_ENVS = 100


def evaluation_seed(run_seed: int, index: int) -> int:
    """A seed for evaluation `index` of a run, independent of the training streams."""
    return int(np.random.SeedSequence([run_seed, 0xE7A1, index]).generate_state(1)[0])


def evaluate(
    policy,
    env_spec: EnvSpec,
    action_filter,
    thresholds: np.ndarray,
    episodes: int,
    seed: int,
    mode: str = "intervene",
    *,
    precision_steps: int = 0,
    categories: Sequence[Any] = (),
) -> dict[str, Any]:
    """Play `episodes` greedy episodes; return rates over them (training/rates.py).

    `action_filter(observations, proposed, mode, thresholds) -> Filtered`: a method's shield
    (dsmarl.training.methods), or `method.without_shield()` for none.
    precision_steps k > 0 (a dynamic shield, `categories` its spec's): also the shield's
    precision per category, the fraction of the actions it judged unsafe that would have
    crashed (into that category's event) within k steps had they been applied, the policy acting
    greedily and unshielded after the first; replayed from the environments' saved state, so the
    evaluation itself is unchanged.
    """
    action_filter = getattr(action_filter, "for_new_environments", lambda: action_filter)()
    observe_done = getattr(action_filter, "observe_done", lambda done: None)
    precision = PrecisionTally(categories, precision_steps)
    slots = min(episodes, MAX_EVAL_ENVS)
    measures = MeasureTally(env_spec, slots)
    quota = np.full(slots, episodes // slots) + (np.arange(slots) < episodes % slots)
    env = make_vec_env(env_spec, seed=seed, num_envs=slots)
    observations = env.reset()
    acted_on = None  # the result whose observations the next step acts on
    done_count = np.zeros(slots, dtype=np.int64)
    returns = np.zeros(slots)
    outcomes: dict[str, list[np.ndarray]] = {}
    agent_steps = overridden_steps = 0
    while (done_count < quota).any():
        active = done_count < quota
        proposed = policy.act(observations, 0.0)
        filtered = action_filter(observations, proposed, mode, thresholds)
        precision.count(env, policy, proposed, filtered.unsafe, active)
        result = env.step(filtered.applied, terminate=filtered.terminate)
        observe_done(result.done)
        measures.count(result, active)
        returns += np.where(active, result.rewards.mean(axis=1), 0.0)
        agent_steps += int(active.sum()) * env.n_agents
        overridden_steps += int(filtered.overridden[active].sum())
        counted = result.done & active
        if counted.any():
            record = {**episode_record(result, counted), "episode_return": returns[counted]}
            for name, values in record.items():
                outcomes.setdefault(name, []).append(np.array(values))
            done_count += counted
        returns[result.done] = 0.0
        if acted_on is not None:
            env.recycle(acted_on)
        acted_on, observations = result, result.observations
    e = {name: np.concatenate(parts) for name, parts in outcomes.items()}
    rates: dict[str, Any] = {
        "episodes": int(episodes),
        **episode_rates(e, agent_steps, overridden_steps, env.events, env.outcome_names),
    }
    if measures.enabled:
        rates["measures"] = measures.result()
    if precision.enabled:
        rates["shield_precision"] = precision.result()
    return rates


class MeasureTally:
    """The task's own episode measures (`env.outcomes.measures`), each the mean over the
    evaluated episodes of its sum over an episode's steps or its value at the final step."""

    def __init__(self, env_spec: Any, slots: int) -> None:
        self.function = env_spec.measure_function()
        self.enabled = self.function is not None
        if not self.enabled:
            return
        self.layout = env_spec.layout()
        self.aggregates: dict[str, str] = self.function.aggregates
        self.running = {name: np.zeros(slots) for name in self.aggregates}
        self.finished: dict[str, list[np.ndarray]] = {name: [] for name in self.aggregates}

    def count(self, result: Any, active: np.ndarray) -> None:
        if not self.enabled:
            return
        values = self.function(result.final_observations, self.layout)
        moved = active & ~result.shield_terminated  # a refused step moved nothing
        counted = result.done & active
        for name, how in self.aggregates.items():
            value = np.asarray(values[name], dtype=np.float64)
            if how == "sum":
                self.running[name] += np.where(moved, value, 0.0)
                value = self.running[name]
            if counted.any():
                self.finished[name].append(value[counted].copy())
            self.running[name][result.done] = 0.0

    def result(self) -> dict[str, float]:
        return {name: float(np.concatenate(parts).mean()) for name, parts in self.finished.items()}


class PrecisionTally:
    """Per category: the shield's unsafe verdicts, and how many would have crashed within k steps."""

    def __init__(self, categories: Sequence[Any], steps: int) -> None:
        self.categories, self.steps = list(categories), steps
        self.enabled = bool(steps and self.categories)
        self.judged = np.zeros(len(self.categories), dtype=np.int64)
        self.confirmed = np.zeros(len(self.categories), dtype=np.int64)

    def count(self, env, policy, proposed, unsafe: np.ndarray | None, active: np.ndarray) -> None:
        if not self.enabled or unsafe is None or not unsafe[active].any():
            return
        crashed = _counterfactual_crashes(env, policy, proposed, self.steps)
        for c, category in enumerate(self.categories):
            flagged = unsafe[:, :, c] & active[:, None]
            self.judged[c] += int(flagged.sum())
            self.confirmed[c] += int((flagged & crashed[category.event]).sum())

    def result(self) -> dict[str, Any]:
        per_category = {
            category.name: {
                "judged_unsafe": int(self.judged[c]),
                "would_crash": int(self.confirmed[c]),
                "precision": float(self.confirmed[c] / self.judged[c]) if self.judged[c] else None,
            }
            for c, category in enumerate(self.categories)
        }
        return {"steps": self.steps, **per_category}


def _counterfactual_crashes(env, policy, proposed: np.ndarray, steps: int) -> dict[str, np.ndarray]:
    """Per event, (B, n): would each agent crash within `steps` steps had `proposed` been applied?"""
    saved = env.get_state()
    crashed = {event: np.zeros(proposed.shape[:2], dtype=bool) for event in env.events}
    alive = np.ones(proposed.shape[0], dtype=bool)
    actions = proposed
    for _ in range(steps):
        result = env.step(actions)
        for event, agents in result.agent_unsafe.items():
            crashed[event] |= agents & alive[:, None]
        alive &= ~result.done  # after an episode ends its environment has reset: stop there
        if not alive.any():
            break
        actions = policy.act(result.observations, 0.0)
    env.set_state(saved)
    return crashed
