"""The PettingZoo adapter passes PettingZoo's own API and seed tests."""

from __future__ import annotations

import numpy as np
from pettingzoo.test import parallel_api_test, parallel_seed_test

from dsmarl.envs.flocking import parallel_env


def test_parallel_api():
    parallel_api_test(parallel_env(), num_cycles=300)


def test_parallel_seed():
    parallel_seed_test(parallel_env, num_cycles=300)


def test_episode_ends_for_every_agent():
    env = parallel_env(max_steps=5)
    obs, _ = env.reset(seed=0)
    assert set(obs) == set(env.possible_agents) and obs["agent_0"].shape == (15,)
    for _ in range(5):
        obs, _, terms, truncs, _ = env.step({a: np.zeros(2) for a in env.agents})
    assert all(truncs.values()) and not any(terms.values()) and env.agents == []


def test_render_rgb_array():
    env = parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
