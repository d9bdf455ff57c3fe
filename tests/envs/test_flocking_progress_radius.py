"""reward.progress_radius: progress is measured to a circle around the target centre."""

import numpy as np

from dsmarl.envs.flocking import VecFlockingEnv

TARGET = np.array([3.0, 0.0])
# Agent 0 crosses the 0.3-circle (0.32 from the centre -> 0.29), agent 1 moves inside it, agent 2
# approaches from far away.
START = np.array([[2.68, 0.0], [3.0, 0.1], [-2.0, -1.0]])
FORCES = np.array([[[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]]])


def _step(**reward):
    env = VecFlockingEnv(1, seed=0, n_obstacles=0, reward=reward)
    state = env.get_state()
    state["positions"] = START[None].copy()
    state["velocities"] = np.zeros((1, 3, 2))
    state["target"] = TARGET[None].copy()
    state["steps"] = np.zeros(1, np.int64)
    env.set_state(state)
    return env.step(FORCES), env.positions[0]


def _flock(after):
    pairs = [np.linalg.norm(after[i] - after[j]) for i, j in ((0, 1), (0, 2), (1, 2))]
    return -0.1 * np.mean(np.abs(np.array(pairs) - 0.6))


def test_progress_to_a_circle_by_hand():
    result, after = _step(progress_radius=0.3)
    before_d = np.linalg.norm(START - TARGET, axis=1)
    after_d = np.linalg.norm(after - TARGET, axis=1)
    gap = lambda d: np.maximum(d - 0.3, 0.0)  # noqa: E731
    progress = gap(before_d) - gap(after_d)
    # agent 0: only the part of the step outside the circle counts; agent 1: nothing.
    assert before_d[0] > 0.3 > after_d[0]
    np.testing.assert_allclose(progress[0], 0.02, atol=1e-12)
    assert progress[1] == 0.0
    np.testing.assert_allclose(result.rewards[0], 10 * progress.mean() + _flock(after), rtol=1e-12)


def test_radius_zero_is_the_distance_to_the_centre():
    result, after = _step()
    progress = np.linalg.norm(START - TARGET, axis=1) - np.linalg.norm(after - TARGET, axis=1)
    np.testing.assert_allclose(result.rewards[0], 10 * progress.mean() + _flock(after), rtol=1e-12)
