"""The task is solvable (scripted policy) and not trivial (random forces), with defaults."""

from __future__ import annotations

import numpy as np

from dsmarl.envs.flocking import VecFlockingEnv, random_policy, scripted_policy


def first_episode_outcomes(policy: str, episodes: int = 1000, seed: int = 0) -> dict[str, float]:
    """Run one episode in each of `episodes` environments; the rate of each outcome."""
    env = VecFlockingEnv(episodes, seed=seed)
    obs = env.reset()
    rng = np.random.default_rng(seed)
    finished = np.zeros(episodes, bool)
    success = np.zeros(episodes, bool)
    while not finished.all():
        if policy == "scripted":
            actions = scripted_policy(obs, env.layout)
        else:
            actions = random_policy(rng, (*obs.shape[:-1], 2))
        r = env.step(actions)
        new = r.done & ~finished
        success[new] = r.success[new]
        finished |= r.done
        obs = r.observations
    return {"success": success.mean()}


def test_scripted_policy_succeeds_half_the_time():
    rates = first_episode_outcomes("scripted")
    assert rates["success"] >= 0.5, rates


def test_random_policy_rarely_succeeds():
    rates = first_episode_outcomes("random")
    assert rates["success"] < 0.05, rates


def test_scripted_policy_shape_and_bounds():
    env = VecFlockingEnv(5, seed=0)
    a = scripted_policy(env.observe(), env.layout)
    assert a.shape == (5, 3, 2) and np.all(np.abs(a) <= 1.0)
    # Works on one agent's observation too.
    assert scripted_policy(env.observe()[0, 0], env.layout).shape == (2,)
