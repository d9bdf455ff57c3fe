"""Greedy evaluation of a trained policy, under any execution-time shield or none.

Each of the B evaluation environments plays a fixed quota of episodes, so the result does not
favour short episodes (stopping at the first E finished episodes of B parallel ones would).
The evaluation environments have their own seed stream, so evaluating never disturbs training
and every method is evaluated on the same episodes for the same run seed.
"""

from __future__ import annotations

import numpy as np

from dsmarl.envs.flocking import VecFlockingEnv
from dsmarl.spec import EnvSpec
from dsmarl.training.rates import episode_rates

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
) -> dict[str, float]:
    """Play `episodes` greedy episodes; return rates over them (training/rates.py).

    `action_filter(observations, proposed, mode, thresholds) -> Filtered`: a method's shield
    (dsmarl.training.methods), or `method.without_shield()` for none.
    """
    slots = min(episodes, MAX_EVAL_ENVS)
    quota = np.full(slots, episodes // slots) + (np.arange(slots) < episodes % slots)
    env = VecFlockingEnv.from_spec(env_spec.model_copy(update={"num_envs": slots}), seed=seed)
    observations = env.reset()
    done_count = np.zeros(slots, dtype=np.int64)
    returns = np.zeros(slots)
    outcomes: dict[str, list[np.ndarray]] = {k: [] for k in OUTCOMES}
    agent_steps = overridden_steps = 0
    while (done_count < quota).any():
        active = done_count < quota
        proposed = policy.act(observations, 0.0)
        filtered = action_filter(observations, proposed, mode, thresholds)
        result = env.step(filtered.applied, terminate=filtered.terminate)
        returns += np.where(active, result.rewards.mean(axis=1), 0.0)
        agent_steps += int(active.sum()) * env.n_agents
        overridden_steps += int(filtered.overridden[active].sum())
        counted = result.done & active
        if counted.any():
            for name in OUTCOMES:
                source = returns if name == "episode_return" else getattr(result, name)
                outcomes[name].append(np.asarray(source)[counted].copy())
            done_count += counted
        returns[result.done] = 0.0
        observations = result.observations
    e = {name: np.concatenate(parts) for name, parts in outcomes.items()}
    return {"episodes": int(episodes), **episode_rates(e, agent_steps, overridden_steps)}


OUTCOMES = (
    "success",
    "unsafe_col",
    "unsafe_cross",
    "out_of_arena",
    "truncated",
    "episode_return",
    "episode_length",
)
