"""The simple_spread kernel (dsmarl.envs.mpe.spread_kernel, design §15) is mpe2's
simple_spread_v4 step for step: from the same state and forces, the same positions, velocities,
observations, rewards and collisions, bit for bit (float64 state, float32 observations).

Tolerance: none. Every comparison below is exact equality; the kernel repeats mpe2's float64
operations in mpe2's order (contact forces pair by pair, logaddexp as numpy computes it), so any
difference is a difference in the dynamics.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dsmarl.envs import make_vec_env
from dsmarl.envs.mpe import spread
from dsmarl.envs.mpe.spread_kernel import VecSpreadEnv, reset_state, spread_step, unsupported
from dsmarl.envs.parallel_vec_env import VecParallelEnv
from dsmarl.spec import load_spec

mpe2 = pytest.importorskip("mpe2")
from mpe2 import simple_spread_v4  # noqa: E402

SPEC = Path(__file__).resolve().parents[2] / "specs" / "mpe-spread" / "maddpg.yaml"


@pytest.fixture(scope="module")
def task():
    return load_spec(SPEC).env


def _differences(reference, kernel) -> list[str]:
    """The StepResult fields in which two vectorised environments' steps differ."""
    return reference.differences(kernel)


def _play(reference, kernel, episodes: int, seed: int) -> tuple[int, list[str]]:
    """Step both with the same random forces (some beyond the bounds) and shield terminations
    until `episodes` episodes have ended in each copy; (episodes ended in all, the first
    differing fields)."""
    rng = np.random.default_rng(seed)
    b, n = kernel.num_envs, kernel.n_agents
    assert np.array_equal(reference.observe(), kernel.observe())
    ended = np.zeros(b, dtype=np.int64)
    steps = 0
    while ended.min() < episodes:
        forces = rng.uniform(-1.3, 1.3, (b, n, 2))
        terminate = rng.random(b) < 0.01
        expected, got = reference.step(forces, terminate), kernel.step(forces, terminate)
        steps += 1
        differing = _differences(expected, got)
        if differing:
            return int(ended.sum()), [f"step {steps}", *differing]
        ended += expected.done
    return int(ended.sum()), []


def test_a_spec_with_the_kernel_builds_it(task):
    assert task.kernel == "mpe_spread"
    assert isinstance(make_vec_env(task, seed=0), VecSpreadEnv)
    copies = task.model_copy(update={"kernel": None})
    assert isinstance(make_vec_env(copies, seed=0), VecParallelEnv)


def test_the_kernel_plays_mpe2_s_own_episodes(task):
    """100 episodes in each of 4 copies (the fast loop); the slow test plays 1,000+."""
    reference = VecParallelEnv(task, num_envs=4, seed=11)
    kernel = VecSpreadEnv(task, num_envs=4, seed=11)
    _, differing = _play(reference, kernel, episodes=25, seed=1)
    assert differing == []


@pytest.mark.slow
def test_the_kernel_plays_a_thousand_of_mpe2_s_episodes_bit_for_bit(task):
    reference = VecParallelEnv(task, num_envs=40, seed=5)
    kernel = VecSpreadEnv(task, num_envs=40, seed=5)
    episodes, differing = _play(reference, kernel, episodes=25, seed=2)
    assert differing == []
    assert episodes >= 1000


def test_the_episodes_start_where_mpe2_s_reset_puts_them():
    env = simple_spread_v4.parallel_env(N=3, continuous_actions=True)
    env.reset(seed=1234)
    world = env.unwrapped.world
    agents, landmarks = reset_state(1234, 3, 3)
    np.testing.assert_array_equal(agents, [a.state.p_pos for a in world.agents])
    np.testing.assert_array_equal(landmarks, [lm.state.p_pos for lm in world.landmarks])


# ------------------------------------------------------------------- states mpe2 rarely draws


def _mpe2_step(positions, velocities, landmarks, forces, world_changes=None):
    """mpe2 stepped once from a state set by hand: (positions, velocities, observations,
    rewards) after the step."""
    env = simple_spread_v4.parallel_env(N=3, continuous_actions=True)
    env.reset(seed=0)
    world = env.unwrapped.world
    for name, value in (world_changes or {}).items():
        setattr(world, name, value)
    for agent, p, v in zip(world.agents, positions, velocities, strict=True):
        agent.state.p_pos = np.array(p, dtype=np.float64)
        agent.state.p_vel = np.array(v, dtype=np.float64)
    for landmark, p in zip(world.landmarks, landmarks, strict=True):
        landmark.state.p_pos = np.array(p, dtype=np.float64)
    actions = spread.force_to_action(np.asarray(forces)).astype(np.float32)
    with np.errstate(invalid="ignore", divide="ignore"):
        obs, rewards, *_ = env.step(dict(zip(env.agents, actions, strict=True)))
    return (
        np.array([a.state.p_pos for a in world.agents]),
        np.array([a.state.p_vel for a in world.agents]),
        np.stack([obs[a] for a in env.possible_agents]).astype(np.float64),
        np.array([rewards[a] for a in env.possible_agents]),
    )


def _kernel_step(positions, velocities, landmarks, forces):
    pos = np.array([positions], dtype=np.float64)
    vel = np.array([velocities], dtype=np.float64)
    obs, rewards = np.zeros((1, 3, 18)), np.zeros((1, 3))
    spread_step(
        pos, vel, np.array([landmarks], dtype=np.float64), np.array([forces], dtype=np.float64),
        np.ones(1, dtype=bool), 0.5, obs, rewards,
    )  # fmt: skip
    return pos[0], vel[0], obs[0], rewards[0]


LANDMARKS = [[0.5, 0.5], [-0.5, 0.2], [0.1, -0.8]]
EDGE_CASES = {
    # agents 0 and 1 overlapping deeply, agent 2 touching agent 1 exactly (|d| = 0.3)
    "contacts": ([[0.0, 0.0], [0.1, 0.05], [0.4, 0.05]], [[0.3, 0.0], [-0.2, 0.1], [0.0, 0.0]]),
    # agents 0 and 1 a hair apart: a contact force near its largest
    "nearly on top": ([[0.2, 0.2], [0.2 + 1e-12, 0.2], [-0.7, 0.9]], [[0.0] * 2] * 3),
    # agents 0 and 1 at the same point: mpe2 divides by the zero distance (NaN), and so does
    # the kernel
    "on top": ([[0.2, 0.2], [0.2, 0.2], [-0.7, 0.9]], [[0.1, 0.0], [0.0, 0.0], [0.0, 0.0]]),
    "far apart, fast": ([[-3.0, 2.0], [5.0, -1.0], [0.0, 0.0]], [[2.0, -1.5], [0.0, 3.0], [-1, 1]]),
}


@pytest.mark.parametrize("case", list(EDGE_CASES))
def test_states_mpe2_rarely_draws_step_alike(case):
    positions, velocities = EDGE_CASES[case]
    forces = [[1.0, -0.4], [-2.0, 0.3], [0.05, 0.0]]
    expected = _mpe2_step(positions, velocities, LANDMARKS, forces)
    got = _kernel_step(positions, velocities, LANDMARKS, forces)
    names = ("positions", "velocities", "obs", "rewards")
    for name, want, have in zip(names, expected, got, strict=True):
        np.testing.assert_array_equal(have, want, err_msg=f"{case}: {name}")
    if case == "on top":
        assert np.isnan(got[1][:2]).all()  # the velocities of the two, the positions next
    if case == "contacts":
        assert (got[3] < expected[3].max() + 1).all() and got[3][0] < got[3][2]  # collision paid


@pytest.mark.parametrize(
    "change", [{"damping": 0.26}, {"contact_force": 101.0}, {"dt": 0.11}, {"contact_margin": 2e-3}]
)
def test_the_comparison_sees_a_changed_term_of_the_dynamics(change):
    """The check is sharp: mpe2 with one term of its dynamics changed no longer agrees."""
    positions, velocities = EDGE_CASES["contacts"]
    forces = [[1.0, -0.4], [-2.0, 0.3], [0.05, 0.0]]
    expected = _mpe2_step(positions, velocities, LANDMARKS, forces, world_changes=change)
    got = _kernel_step(positions, velocities, LANDMARKS, forces)
    assert not all(np.array_equal(a, b) for a, b in zip(expected, got, strict=True))


def test_the_kernel_refuses_what_it_does_not_implement():
    assert unsupported("mpe2.simple_spread_v4:parallel_env", {"continuous_actions": True}) is None
    assert "simple_tag" in unsupported("mpe2.simple_tag_v4:parallel_env", {})
    assert "continuous_actions" in unsupported("mpe2.simple_spread_v4:parallel_env", {})
    partial = {"continuous_actions": True, "num_agent_neighbors": 1}
    assert "full observability" in unsupported("mpe2.simple_spread_v4:parallel_env", partial)
    assert "terminate_on_success" in unsupported(
        "mpe2.simple_spread_v4:parallel_env",
        {"continuous_actions": True, "terminate_on_success": True},
    )


def test_state_round_trip_mid_episode_gives_the_same_future(task):
    env = VecSpreadEnv(task, num_envs=3, seed=2)
    rng = np.random.default_rng(0)
    for _ in range(7):
        env.step(rng.uniform(-1, 1, (3, 3, 2)))
    state = env.get_state()
    forces = [rng.uniform(-1, 1, (3, 3, 2)) for _ in range(30)]
    first = [env.step(f) for f in forces]
    again = VecSpreadEnv(task, num_envs=3, seed=99)
    again.set_state(state)
    for f, expected in zip(forces, first, strict=True):
        assert _differences(expected, again.step(f)) == []
