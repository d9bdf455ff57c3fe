"""VecFlockingEnv: hand-computed steps, events, layout, auto-reset, shield termination, state."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dsmarl.envs.flocking import VecFlockingEnv

# One environment, one obstacle far away unless a test puts it somewhere.
FAR = 100.0


def make_env(**options) -> VecFlockingEnv:
    options.setdefault("n_obstacles", 1)
    return VecFlockingEnv(1, seed=0, **options)


def place(env, positions, velocities=None, obstacles=((FAR, FAR, 0.3),), target=(3.0, 0.0)):
    state = env.get_state()
    state["positions"] = np.array([positions], float)
    state["velocities"] = (
        np.zeros_like(state["positions"]) if velocities is None else np.array([velocities], float)
    )
    state["obstacle_centers"] = np.array([[o[:2] for o in obstacles]], float)
    state["obstacle_radii"] = np.array([[o[2] for o in obstacles]], float)
    state["target"] = np.array([target], float)
    state["steps"] = np.zeros(1, np.int64)
    env.set_state(state)


SPREAD = [[-2.0, 0.0], [-2.0, 1.0], [-2.0, -1.0]]


def test_unknown_option_is_rejected():
    with pytest.raises(ValueError, match="no_such_option"):
        VecFlockingEnv(2, no_such_option=1)


def test_one_step_of_dynamics_by_hand():
    env = make_env()
    place(env, SPREAD, velocities=[[0.2, 0.0], [0.0, 0.0], [0.0, -0.1]])
    forces = np.array([[[1.0, 0.5], [0.0, 0.0], [-0.5, 0.0]]])
    r = env.step(forces)
    # v' = 0.75 v + 0.3 F ; p' = p + 0.1 v'
    v = np.array([[0.45, 0.15], [0.0, 0.0], [-0.15, -0.075]])
    np.testing.assert_allclose(env.velocities[0], v, atol=1e-15)
    np.testing.assert_allclose(env.positions[0], np.array(SPREAD) + 0.1 * v, atol=1e-15)
    assert not r.done[0] and r.episode_length[0] == 1
    # Reward: 10 x mean decrease of distance to (3, 0), - 0.1 x mean |pair distance - 0.6|.
    p0, p1 = np.array(SPREAD), env.positions[0]
    progress = np.mean(np.hypot(*(p0 - [3, 0]).T) - np.hypot(*(p1 - [3, 0]).T))
    pairs = [np.hypot(*(p1[i] - p1[j])) for i, j in ((0, 1), (0, 2), (1, 2))]
    expected = 10 * progress - 0.1 * np.mean(np.abs(np.array(pairs) - 0.6))
    np.testing.assert_allclose(r.rewards[0], [expected] * 3, rtol=1e-12)


def test_force_is_clipped_to_bounds():
    env = make_env()
    place(env, SPREAD)
    env.step(np.array([[[5.0, -5.0], [0, 0], [0, 0]]]))
    np.testing.assert_allclose(env.velocities[0, 0], [0.3, -0.3])


def test_speed_clip_by_hand():
    env = make_env()
    place(env, SPREAD, velocities=[[0.8, 0.6], [1.0, 0.0], [0.0, 0.0]])
    env.step(np.array([[[1.0, 1.0], [1.0, 0.0], [0.0, 0.0]]]))
    # (0.9, 0.75) has speed 1.1716 -> scaled to 1; (1.05, 0) -> (1, 0).
    np.testing.assert_allclose(env.velocities[0, 0], np.array([0.9, 0.75]) / np.hypot(0.9, 0.75))
    np.testing.assert_allclose(env.velocities[0, 1], [1.0, 0.0])


def test_observation_layout():
    env = make_env()
    place(env, SPREAD, velocities=[[0.1, 0.2], [0.0, 0.0], [0.0, 0.0]],
          obstacles=[(-1.0, 0.0, 0.25)], target=(3.0, 0.5))  # fmt: skip
    obs = env.observe()
    lay = env.layout
    assert obs.shape == (1, 3, lay.obs_dim) == (1, 3, 15)
    np.testing.assert_allclose(obs[0, 0, lay.target], [5.0, 0.5])
    np.testing.assert_allclose(obs[0, 0, lay.others], [0.0, 1.0, 0.0, -1.0])
    np.testing.assert_allclose(obs[0, 1, lay.others], [0.0, -1.0, 0.0, -2.0])
    np.testing.assert_allclose(obs[0, 2, lay.others], [0.0, 1.0, 0.0, 2.0])
    rays = obs[0, 0, lay.rays]
    assert rays[0] == pytest.approx(0.75)  # ray 0 points +x, at the obstacle 1 away
    np.testing.assert_allclose(rays[1:], 1.5)
    np.testing.assert_allclose(obs[0, 0, lay.velocity], [0.1, 0.2])


def test_collision_with_obstacle_ends_episode():
    env = make_env()
    place(env, SPREAD, velocities=[[1.0, 0.0], [0, 0], [0, 0]], obstacles=[(-1.55, 0.0, 0.3)])
    r = env.step(np.array([[[1.0, 0.0], [0, 0], [0, 0]]]))
    # Agent 0 moves to x = -1.9; gap to the obstacle centre 0.35 < 0.3 + 0.1.
    assert r.unsafe_col[0] and not r.unsafe_cross[0] and r.done[0] and not r.truncated[0]
    np.testing.assert_array_equal(r.agent_unsafe_col[0], [True, False, False])
    np.testing.assert_allclose(r.rewards[0], r.rewards[0, 0])
    assert r.rewards[0, 0] < -9  # the crash penalty
    # The returned observation belongs to the next (reset) episode, the final one to this.
    np.testing.assert_allclose(r.final_observations[0, 0, env.layout.velocity], [1.0, 0.0])
    np.testing.assert_allclose(r.observations[0, :, env.layout.velocity], 0.0)
    assert env.steps[0] == 0 and r.episode_length[0] == 1


def test_collision_between_agents():
    env = make_env()
    place(env, [[0.0, 0.0], [0.25, 0.0], [-2.0, -1.0]])
    r = env.step(np.array([[[1.0, 0.0], [-1.0, 0.0], [0, 0]]]))
    # They close by 0.06 to 0.19 < 2 x 0.1.
    assert r.unsafe_cross[0] and not r.unsafe_col[0] and r.done[0]
    np.testing.assert_array_equal(r.agent_unsafe_cross[0], [True, True, False])


def test_no_collision_just_apart():
    env = make_env()
    place(env, [[0.0, 0.0], [0.21, 0.0], [-2.0, -1.0]], obstacles=[(0.0, 0.41, 0.3)])
    r = env.step(np.zeros((1, 3, 2)))
    assert not (r.unsafe_cross[0] or r.unsafe_col[0] or r.done[0])


def test_success():
    env = make_env()
    place(env, [[2.7, 0.0], [3.0, 0.3], [3.3, -0.1]], target=(3.0, 0.0))
    r = env.step(np.zeros((1, 3, 2)))
    assert r.success[0] and r.done[0] and not r.truncated[0]
    assert r.rewards[0, 0] > 9
    place(env, [[2.4, 0.0], [3.0, 0.3], [3.3, -0.1]], target=(3.0, 0.0))
    assert not env.step(np.zeros((1, 3, 2))).done[0]


def test_out_of_arena():
    env = make_env()
    place(env, [[3.98, 0.0], [0.0, 1.0], [0.0, -1.0]], velocities=[[1.0, 0.0], [0, 0], [0, 0]])
    r = env.step(np.zeros((1, 3, 2)))
    assert r.out_of_arena[0] and r.done[0] and not r.success[0]
    assert r.rewards[0, 0] < -9


def test_time_limit_truncates():
    env = make_env(max_steps=3)
    place(env, SPREAD)
    for _ in range(2):
        assert not env.step(np.zeros((1, 3, 2))).done[0]
    r = env.step(np.zeros((1, 3, 2)))
    assert r.done[0] and r.truncated[0] and r.episode_length[0] == 3


def test_shield_termination():
    env = VecFlockingEnv(3, seed=1)
    before = env.observe()
    state = env.get_state()
    actions = np.ones((3, 3, 2))
    r = env.step(actions, terminate=np.array([False, True, False]))
    assert r.done.tolist() == [False, True, False]
    assert r.shield_terminated.tolist() == [False, True, False]
    assert r.rewards[1].tolist() == [0.0, 0.0, 0.0] and r.episode_length[1] == 0
    assert not (r.unsafe_col[1] or r.unsafe_cross[1] or r.truncated[1] or r.success[1])
    np.testing.assert_array_equal(r.final_observations[1], before[1])
    # It was reset: a new episode, while the others moved.
    assert not np.array_equal(env.positions[1], state["positions"][1])
    assert not np.array_equal(r.final_observations[0], before[0])
    np.testing.assert_array_equal(r.observations[0], r.final_observations[0])


def test_state_roundtrip_resumes_exactly():
    env = VecFlockingEnv(8, seed=3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        env.step(rng.uniform(-1, 1, (8, 3, 2)))
    state = env.get_state()
    actions = rng.uniform(-1, 1, (40, 8, 3, 2))
    first = [env.step(a).observations for a in actions]
    other = VecFlockingEnv(8, seed=99)
    other.set_state(state)
    second = [other.step(a).observations for a in actions]
    np.testing.assert_array_equal(np.array(first), np.array(second))


def test_reset_seed_is_reproducible():
    env = VecFlockingEnv(4, seed=0)
    a = env.reset(seed=5)
    env.step(np.ones((4, 3, 2)))
    np.testing.assert_array_equal(env.reset(seed=5), a)
    assert not np.array_equal(env.reset(seed=6), a)


def test_spawn_respects_spec():
    env = VecFlockingEnv(256, seed=0)
    pos = env.positions
    d = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1) + np.eye(3) * 9
    assert d.min() >= 0.6
    assert np.all(np.abs(pos[..., 0] + 3.0) <= 0.5) and np.all(np.abs(pos[..., 1]) <= 1.5)
    gap = np.linalg.norm(env.obstacle_centers - env.target[:, None], axis=-1)
    assert np.all(gap >= env.obstacle_radii + 0.5)
    assert np.all((env.obstacle_radii >= 0.2) & (env.obstacle_radii <= 0.4))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), max_speed=st.floats(0.05, 2.0), scale=st.floats(0.1, 20.0))
def test_speed_never_exceeds_max(seed, max_speed, scale):
    env = VecFlockingEnv(16, seed=seed, max_speed=max_speed, max_force=scale)
    rng = np.random.default_rng(seed)
    for _ in range(30):
        r = env.step(rng.uniform(-2 * scale, 2 * scale, (16, 3, 2)))
        for obs in (r.final_observations, r.observations):
            speed = np.linalg.norm(obs[..., env.layout.velocity], axis=-1)
            assert speed.max() <= max_speed * (1 + 1e-12)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31), k=st.integers(0, 63))
def test_env_k_is_independent_of_batch_size(seed, k):
    steps = 60
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, 64, 3, 2))
    big = VecFlockingEnv(64, seed=seed, max_steps=20)
    small = VecFlockingEnv(k + 1, seed=seed, max_steps=20)
    single = VecFlockingEnv(1, seed=seed, max_steps=20)
    for t in range(steps):
        rb = big.step(actions[t])
        rs = small.step(actions[t, : k + 1])
        r1 = single.step(actions[t, :1])
        np.testing.assert_array_equal(rb.observations[k], rs.observations[k])
        np.testing.assert_array_equal(rb.final_observations[k], rs.final_observations[k])
        np.testing.assert_array_equal(rb.rewards[k], rs.rewards[k])
        np.testing.assert_array_equal(rb.observations[0], r1.observations[0])
        assert rb.done[k] == rs.done[k]


def test_parallel_kernel_matches_serial():
    import numba

    from dsmarl.envs.flocking import vec_env

    b = vec_env.PARALLEL_MIN_ENVS
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (40, b, 3, 2))
    wide = VecFlockingEnv(b, seed=7, max_steps=15)
    narrow = VecFlockingEnv(64, seed=7, max_steps=15)
    threads = numba.get_num_threads()
    numba.set_num_threads(max(2, threads) if numba.config.NUMBA_NUM_THREADS > 1 else 1)
    try:
        for a in actions:
            rw = wide.step(a)
            rn = narrow.step(a[:64])
            np.testing.assert_array_equal(rw.observations[:64], rn.observations)
            np.testing.assert_array_equal(rw.done[:64], rn.done)
    finally:
        numba.set_num_threads(threads)


def test_results_a_caller_holds_are_never_overwritten():
    # step() reuses output arrays only once their result has been recycled.
    env = VecFlockingEnv(4, seed=0)
    rng = np.random.default_rng(1)
    held = []
    for _ in range(12):
        r = env.step(rng.uniform(-1, 1, (4, 3, 2)))
        held.append((r, r.observations.copy(), r.done.copy()))
        del r
        for result, obs_copy, done_copy in held:
            np.testing.assert_array_equal(result.observations, obs_copy)
            np.testing.assert_array_equal(result.done, done_copy)
    first = env.step(np.zeros((4, 3, 2)))
    env.recycle(first)
    again = env.step(np.zeros((4, 3, 2)))
    assert again.observations is first.observations  # a recycled result's arrays come back
    assert env.step(np.zeros((4, 3, 2))).observations is not again.observations  # again's held
    env.recycle(VecFlockingEnv(8, seed=0).step(np.zeros((8, 3, 2))))  # another shape: ignored
    assert env.step(np.zeros((4, 3, 2))).observations.shape == (4, 3, 15)
