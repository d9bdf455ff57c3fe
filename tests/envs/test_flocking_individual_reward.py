"""reward.shared: false gives each agent its own progress and its own crash / exit penalty."""

import numpy as np

from dsmarl.envs.flocking import VecFlockingEnv

FAR = 100.0


def _env(**reward) -> VecFlockingEnv:
    env = VecFlockingEnv(1, seed=0, n_obstacles=1, reward=reward)
    state = env.get_state()
    state["positions"] = np.array([[[0.0, 0.0], [0.25, 0.0], [-2.0, -1.0]]])
    state["velocities"] = np.zeros((1, 3, 2))
    state["obstacle_centers"] = np.array([[[FAR, FAR]]])
    state["obstacle_radii"] = np.array([[0.3]])
    state["target"] = np.array([[3.0, 0.0]])
    state["steps"] = np.zeros(1, np.int64)
    env.set_state(state)
    return env


def test_individual_rewards_by_hand():
    actions = np.array([[[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]]])
    before = np.array([[0.0, 0.0], [0.25, 0.0], [-2.0, -1.0]])
    env = _env(shared=False)
    result = env.step(actions)
    after = before + 0.1 * np.array([[0.3, 0.0], [-0.3, 0.0], [0.0, 0.3]])
    target = np.array([3.0, 0.0])
    progress = np.linalg.norm(before - target, axis=1) - np.linalg.norm(after - target, axis=1)
    pairs = [np.linalg.norm(after[i] - after[j]) for i, j in ((0, 1), (0, 2), (1, 2))]
    flock = -0.1 * np.mean(np.abs(np.array(pairs) - 0.6))
    # Agents 0 and 1 collide (0.19 apart < 0.2) and pay the crash penalty; agent 2 does not.
    expected = 10 * progress + flock - 10 * np.array([1.0, 1.0, 0.0])
    assert result.unsafe_cross[0]
    np.testing.assert_allclose(result.rewards[0], expected, rtol=1e-12)

    shared = _env().step(actions)
    np.testing.assert_allclose(shared.rewards[0], 10 * progress.mean() + flock - 10, rtol=1e-12)
