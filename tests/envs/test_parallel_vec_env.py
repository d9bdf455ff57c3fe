"""VecParallelEnv (dsmarl.envs.parallel_vec_env): B copies of a PettingZoo task behind the
vectorised interface the trainer steps, checked against mpe2's own simple_spread."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dsmarl.envs import make_vec_env
from dsmarl.envs.mpe import spread
from dsmarl.envs.parallel_vec_env import ReplayMismatchError, VecParallelEnv, episode_seed
from dsmarl.spec import load_spec

pytest.importorskip("mpe2")
from mpe2 import simple_spread_v4

ROOT = Path(__file__).resolve().parents[2]
# mpe2's own environments, stepped one by one (the spec's kernel aside)
TASK = load_spec(ROOT / "specs" / "mpe-spread" / "ds-maddpg.yaml").env.model_copy(
    update={"kernel": None}
)
AGENTS = ("agent_0", "agent_1", "agent_2")


def raw_env():
    return simple_spread_v4.parallel_env(
        N=3, local_ratio=0.5, max_cycles=25, continuous_actions=True
    )


def forces(rng: np.random.Generator, b: int) -> np.ndarray:
    return rng.uniform(-1, 1, (b, 3, 2))


def test_make_vec_env_builds_the_copies_the_spec_names():
    env = make_vec_env(TASK, seed=3, num_envs=5)
    assert isinstance(env, VecParallelEnv)
    assert (env.num_envs, env.n_agents, env.obs_dim) == (5, 3, 18)
    assert np.array_equal(env.action_high, [1.0, 1.0]) and np.array_equal(env.action_low, [-1, -1])


def test_each_copy_plays_the_raw_environment_from_its_episode_seed():
    env = VecParallelEnv(TASK, num_envs=3, seed=11)
    first = env.observe()
    rng = np.random.default_rng(0)
    applied = [forces(rng, 3) for _ in range(25)]
    results = [env.step(f) for f in applied]
    for k in range(3):
        raw = raw_env()
        observations, _ = raw.reset(seed=episode_seed(11, k, 0))
        assert np.array_equal(first[k], np.stack([observations[a] for a in AGENTS]))
        for t, f in enumerate(applied):
            action = spread.force_to_action(f[k]).astype(np.float32)
            observations, rewards, _, truncations, _ = raw.step(
                dict(zip(AGENTS, action, strict=True))
            )
            stacked = np.stack([observations[a] for a in AGENTS])
            assert np.array_equal(results[t].final_observations[k], stacked)
            assert np.array_equal(results[t].rewards[k], [rewards[a] for a in AGENTS])
        assert all(truncations.values())
    last = results[-1]
    assert last.done.all() and last.truncated.all() and (last.episode_length == 25).all()
    # the copies were reset inside the step: their next observations are episode 1's first
    raw = raw_env()
    observations, _ = raw.reset(seed=episode_seed(11, 2, 1))
    assert np.array_equal(last.observations[2], np.stack([observations[a] for a in AGENTS]))


def test_an_event_counts_for_the_episode_in_which_it_happened():
    """MPE's contacts end nothing: unsafe_cross says whether one began at any step so far."""
    env = VecParallelEnv(TASK, num_envs=8, seed=0)
    rng = np.random.default_rng(1)
    seen = np.zeros(8, dtype=bool)
    for _ in range(25):
        result = env.step(forces(rng, 8))
        seen |= result.agent_unsafe_cross.any(axis=1)
        assert np.array_equal(result.unsafe_cross, seen)
        # the task's own event only: nothing of the flocking task's
        assert list(result.unsafe) == list(result.agent_unsafe) == ["cross"]
        assert result.outcomes == {} and env.events == ("cross",)
    assert result.done.all() and seen.any()
    after = env.step(np.zeros((8, 3, 2)))
    assert np.array_equal(after.unsafe_cross, after.agent_unsafe_cross.any(axis=1))


def test_terminate_ends_those_copies_before_their_actions():
    env = VecParallelEnv(TASK, num_envs=2, seed=0)
    rng = np.random.default_rng(2)
    for _ in range(3):
        env.step(forces(rng, 2))
    before = env.observe()
    result = env.step(forces(rng, 2), terminate=np.array([True, False]))
    assert result.done.tolist() == [True, False]
    assert result.shield_terminated.tolist() == [True, False]
    assert np.array_equal(result.final_observations[0], before[0])
    assert result.episode_length.tolist() == [3, 4] and not result.truncated.any()


def test_state_round_trip_mid_episode_gives_the_same_future():
    rng = np.random.default_rng(3)
    env = VecParallelEnv(TASK, num_envs=3, seed=5)
    for _ in range(37):  # copies in their second episode, 12 steps in
        env.step(forces(rng, 3))
    state = env.get_state()
    future = [forces(rng, 3) for _ in range(30)]
    expected = [env.step(f) for f in future]
    restored = VecParallelEnv(TASK, num_envs=3, seed=99)
    restored.set_state(state)
    assert np.array_equal(restored.observe(), state["observations"])
    for f, want in zip(future, expected, strict=True):
        got = restored.step(f)
        assert got.differences(want) == []


def test_a_replay_that_misses_the_saved_observations_is_an_error():
    env = VecParallelEnv(TASK, num_envs=2, seed=5)
    env.step(forces(np.random.default_rng(4), 2))
    state = env.get_state()
    state["actions"] = state["actions"] * 0  # not what was applied
    with pytest.raises(ReplayMismatchError, match="seed and actions"):
        VecParallelEnv(TASK, num_envs=2, seed=5).set_state(state)
