"""MPE simple_spread as a task (dsmarl.envs.mpe, design §15): the action map, the motion model,
I_cross, the backup, the events and success, on hand-computed cases and against mpe2 itself."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dsmarl.core.layout import SliceLayout
from dsmarl.envs.mpe import greedy_forces, spread
from dsmarl.shield import ShieldContext
from dsmarl.spec import BackupSpec

mpe2 = pytest.importorskip("mpe2")
from mpe2 import simple_spread_v4  # noqa: E402

SLICES = {"velocity": (0, 2), "position": (2, 4), "landmarks": (4, 10), "others": (10, 14)}
LAYOUT = SliceLayout.of(3, 18, SLICES, {"agent_size": 0.15, "success_radius": 0.1})
# MPE's motion model (specs/mpe-spread): dt 0.1, damping 0.25, sensitivity 5, mass 1, no limit
CONTEXT = ShieldContext(LAYOUT, 0.1, 0.25, 5.0, 1.0, math.inf, -1.0, 1.0)


def observations(velocity=None, others=None, landmarks=None) -> np.ndarray:
    """(1, 3, 18) observations with the given per-agent parts (zeros elsewhere)."""
    obs = np.zeros((1, 3, 18))
    for name, value in (("velocity", velocity), ("others", others), ("landmarks", landmarks)):
        if value is not None:
            obs[0, :, LAYOUT[name]] = np.asarray(value, dtype=np.float64).reshape(3, -1)
    return obs


def placed(positions, velocities=None, landmarks=None) -> np.ndarray:
    """Observations of three agents at `positions` (3, 2), as MPE writes them."""
    p = np.asarray(positions, dtype=np.float64)
    v = np.zeros((3, 2)) if velocities is None else np.asarray(velocities, dtype=np.float64)
    marks = np.zeros((3, 2)) if landmarks is None else np.asarray(landmarks, dtype=np.float64)
    obs = np.zeros((1, 3, 18))
    for i in range(3):
        obs[0, i, 0:2] = v[i]
        obs[0, i, 2:4] = p[i]
        obs[0, i, 4:10] = (marks - p[i]).reshape(-1)
        obs[0, i, 10:14] = (np.delete(p, i, axis=0) - p[i]).reshape(-1)
    return obs


def make_env(**kwargs):
    return simple_spread_v4.parallel_env(N=3, max_cycles=25, continuous_actions=True, **kwargs)


def stack(obs: dict, agents) -> np.ndarray:
    return np.stack([obs[a] for a in agents]).astype(np.float64)[None]


# ---------------------------------------------------------------------- the action map


def test_force_to_action_by_hand():
    actions = spread.force_to_action(np.array([[0.3, -0.7], [-2.0, 0.5]]))
    np.testing.assert_array_equal(actions[0], [0.0, 0.0, 0.3, 0.7, 0.0])
    np.testing.assert_array_equal(actions[1], [0.0, 1.0, 0.0, 0.0, 0.5])  # clipped to [-1, 1]


def test_action_to_force_by_hand_ignores_no_action_and_clips():
    actions = np.array([[0.9, 0.25, 0.75, 0.5, 0.0], [0.0, -1.0, 2.0, 0.0, 1.0]])
    np.testing.assert_array_equal(spread.action_to_force(actions), [[0.5, -0.5], [1.0, 1.0]])


def test_the_inverse_is_exact_for_forces_in_bounds():
    forces = np.random.default_rng(0).uniform(-1.5, 1.5, (1000, 2))
    back = spread.action_to_force(spread.force_to_action(forces))
    np.testing.assert_array_equal(back, np.clip(forces, -1.0, 1.0))


def test_float32_actions_subtract_in_float32_as_mpe_does():
    action = np.array([0.0, 1e-8, 1.0, 0.0, 0.0], dtype=np.float32)
    assert spread.action_to_force(action)[0] == np.float64(action[2] - action[1]) == 1.0


def test_the_map_is_mpes_force_and_the_motion_constants_are_mpes():
    env = make_env()
    env.reset(seed=3)
    world = env.unwrapped.world
    assert (world.dt, world.damping) == (0.1, 0.25)
    for agent in world.agents:
        assert (agent.size, agent.mass, agent.max_speed, agent.accel) == (0.15, 1.0, None, None)
    rng = np.random.default_rng(1)
    for _ in range(5):
        action = rng.uniform(0, 1, 5).astype(np.float32)
        world.agents[0].state.p_pos = np.array([5.0, 5.0])  # far from the others: no contact
        v = world.agents[0].state.p_vel.copy()
        env.step({a: action if a == "agent_0" else np.zeros(5, np.float32) for a in env.agents})
        expected = v * 0.75 + spread.action_to_force(action) * 5.0 * 0.1
        np.testing.assert_allclose(world.agents[0].state.p_vel, expected, rtol=0, atol=1e-12)


# ---------------------------------------------------------------------- the motion model


def test_two_step_move_by_hand():
    # v = (1, 0), f = (0, 1): v' = 0.75 (1, 0) + 5 * 0.1 (0, 1) = (0.75, 0.5);
    # p_{t+2} - p_t = 0.1 (v + v') = (0.175, 0.05)
    move = spread.two_step_move(np.array([1.0, 0.0]), np.array([0.0, 1.0]), CONTEXT)
    np.testing.assert_allclose(move, [0.175, 0.05], rtol=0, atol=1e-15)


def test_two_step_move_predicts_mpe_positions():
    env = make_env()
    agents = env.possible_agents
    env.reset(seed=0)
    world = env.unwrapped.world
    for agent, position in zip(world.agents, ([-1.5, 0.0], [0.0, 1.5], [1.5, -1.0]), strict=True):
        agent.state.p_pos = np.array(position)  # far apart: no contact force
    rng = np.random.default_rng(2)
    for _ in range(6):
        before = np.array([a.state.p_pos for a in world.agents])
        velocity = np.array([a.state.p_vel for a in world.agents])
        action = {a: rng.uniform(0, 1, 5).astype(np.float32) for a in agents}
        env.step(action)
        env.step({a: rng.uniform(0, 1, 5).astype(np.float32) for a in agents})  # cannot matter
        after = np.array([a.state.p_pos for a in world.agents])
        force = spread.action_to_force(np.stack([action[a] for a in agents]))
        predicted = spread.two_step_move(velocity, force, CONTEXT)
        np.testing.assert_allclose(after - before, predicted, rtol=0, atol=1e-12)


# ---------------------------------------------------------------------- I_cross


def test_agent_clearance_by_hand():
    # agent 0 at rest at the origin, agent 1 at (0.5, 0), agent 2 at (0, -1): gaps 0.2 and 0.7.
    obs = placed([[0.0, 0.0], [0.5, 0.0], [0.0, -1.0]])
    forces = np.zeros((1, 3, 2))
    forces[0, 0] = [1.0, 0.0]  # towards agent 1: move = 0.1 * 0.1 * 5 (1, 0) = (0.05, 0)
    values = spread.agent_clearance(obs, forces, CONTEXT)
    assert values[0, 0] == pytest.approx(0.2 - 0.05, abs=1e-15)
    assert values[0, 1] == pytest.approx(0.2, abs=1e-15)  # at rest: the gap itself
    # agent 2: gap to agent 0 is 0.7, to agent 1 |(0.5, 1)| - 0.3
    assert values[0, 2] == pytest.approx(min(0.7, math.hypot(0.5, 1.0) - 0.3), abs=1e-15)


def test_agent_clearance_counts_own_velocity_and_is_negative_when_overlapping():
    obs = placed([[0.0, 0.0], [0.5, 0.0], [0.0, 2.0]], velocities=[[-1.0, 0.0], [0, 0], [0, 0]])
    values = spread.agent_clearance(obs, np.zeros((1, 3, 2)), CONTEXT)
    # moving away at 1: p_{t+2} - p_t = 0.1 (1 + 0.75) (-1, 0): the gap grows by 0.175
    assert values[0, 0] == pytest.approx(0.2 + 0.175, abs=1e-14)
    overlapping = placed([[0.0, 0.0], [0.2, 0.0], [0.0, 2.0]])
    assert spread.agent_clearance(overlapping, np.zeros((1, 3, 2)), CONTEXT)[0, 0] < 0


def test_agent_clearance_clips_the_force():
    obs = placed([[0.0, 0.0], [0.5, 0.0], [0.0, 2.0]])
    big, unit = np.zeros((1, 3, 2)), np.zeros((1, 3, 2))
    big[0, 0], unit[0, 0] = [9.0, 0.0], [1.0, 0.0]
    np.testing.assert_array_equal(
        spread.agent_clearance(obs, big, CONTEXT), spread.agent_clearance(obs, unit, CONTEXT)
    )


# ---------------------------------------------------------------------- the backup


def test_backup_pushes_away_within_d_cross_and_is_zero_beyond():
    spec = BackupSpec(policy="mpe_repulsive_field", d_cross=0.6, gain=0.01)
    obs = placed([[0.0, 0.0], [0.8, 0.0], [0.0, 3.0]])  # agent 1 at gap 0.5, agent 2 at 2.7
    forces = spread.repulsive_field(obs, CONTEXT, spec)
    weight = (1 / 0.5 - 1 / 0.6) / 0.5**2
    np.testing.assert_allclose(forces[0, 0], [-0.01 * weight, 0.0], atol=1e-14)
    np.testing.assert_allclose(forces[0, 1], [0.01 * weight, 0.0], atol=1e-14)
    np.testing.assert_array_equal(forces[0, 2], [0.0, 0.0])


def test_backup_is_clipped_and_overlaps_push_hardest():
    spec = BackupSpec(policy="mpe_repulsive_field", d_cross=0.6)
    obs = placed([[0.0, 0.0], [0.1, 0.0], [0.0, 3.0]])  # overlapping
    np.testing.assert_array_equal(spread.repulsive_field(obs, CONTEXT, spec)[0, 0], [-1.0, 0.0])


def test_backup_of_symmetric_neighbours_cancels():
    spec = BackupSpec(policy="mpe_repulsive_field", d_cross=0.6, gain=0.001)
    obs = placed([[0.0, 0.0], [0.5, 0.0], [-0.5, 0.0]])
    np.testing.assert_allclose(spread.repulsive_field(obs, CONTEXT, spec)[0, 0], 0.0, atol=1e-15)


# ---------------------------------------------------------------------- events and success


def test_cross_is_a_contact_that_begins():
    apart = placed([[0.0, 0.0], [0.31, 0.0], [0.0, 2.0]])
    touching = placed([[0.0, 0.0], [0.29, 0.0], [0.0, 2.0]])
    began = spread.spread_outcomes(apart, touching, None, LAYOUT).events["cross"]
    np.testing.assert_array_equal(began, [[True, True, False]])
    lasting = spread.spread_outcomes(touching, touching, None, LAYOUT).events["cross"]
    assert not lasting.any()
    parting = spread.spread_outcomes(touching, apart, None, LAYOUT).events["cross"]
    assert not parting.any()


def test_contacts_agree_with_mpes_own_collision_count():
    env = make_env(benchmark_data=True)
    agents = env.possible_agents
    steps = 0
    for episode in range(12):
        obs, _ = env.reset(seed=episode)
        for i, agent in enumerate(agents):
            env.action_space(agent).seed(100 * episode + i)
        while env.agents:
            obs, _, _, _, infos = env.step({a: env.action_space(a).sample() for a in agents})
            ours = spread.contacts(stack(obs, agents), LAYOUT).any(axis=2)[0]
            theirs = np.array([infos[a]["benchmark_data"][1] > 0 for a in agents])
            np.testing.assert_array_equal(ours, theirs)
            steps += 1
    assert steps == 12 * 25


def test_success_needs_a_distinct_agent_per_landmark_within_the_radius():
    marks = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
    on = placed([[0.95, 0.0], [0.0, 0.92], [0.05, 0.0]], landmarks=marks)
    assert spread.covered_by_distinct_agents(on, LAYOUT).tolist() == [True]
    one_out = placed([[0.88, 0.0], [0.0, 0.92], [0.05, 0.0]], landmarks=marks)  # 0.12 away
    assert spread.covered_by_distinct_agents(one_out, LAYOUT).tolist() == [False]
    # two landmarks 0.15 apart, both within 0.1 of agent 0 and of no other agent: not distinct
    crowded = [[0.0, 0.0], [0.15, 0.0], [0.0, 1.0]]
    shared = placed([[0.075, 0.0], [2.0, 2.0], [0.0, 1.0]], landmarks=crowded)
    assert spread.covered_by_distinct_agents(shared, LAYOUT).tolist() == [False]


def test_success_is_vectorized_over_copies():
    marks = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
    on = placed([[0.95, 0.0], [0.0, 0.92], [0.05, 0.0]], landmarks=marks)
    off = placed([[0.5, 0.5], [0.0, 0.92], [0.05, 0.0]], landmarks=marks)
    both = np.concatenate([on, off, on])
    assert spread.covered_by_distinct_agents(both, LAYOUT).tolist() == [True, False, True]


# ---------------------------------------------------------------------- scripted policies


def _success_rate(policy: str, episodes: int) -> float:
    env = make_env()
    agents = env.possible_agents
    succeeded = 0
    for episode in range(episodes):
        obs, _ = env.reset(seed=1000 + episode)
        for i, agent in enumerate(agents):
            env.action_space(agent).seed(7 * episode + i)
        while env.agents:
            current = stack(obs, agents)
            if policy == "greedy":
                actions = spread.force_to_action(greedy_forces(current, LAYOUT))[0]
                obs, *_ = env.step({a: actions[i].astype(np.float32) for i, a in enumerate(agents)})
            else:
                obs, *_ = env.step({a: env.action_space(a).sample() for a in agents})
        succeeded += bool(spread.covered_by_distinct_agents(stack(obs, agents), LAYOUT)[0])
    return succeeded / episodes


@pytest.mark.slow
def test_greedy_assignment_succeeds_and_random_actions_do_not():
    # 500 episodes each (the MPE task, design §15): greedy 0.964, random 0.000
    assert _success_rate("greedy", 30) >= 0.85
    assert _success_rate("random", 30) == 0.0


# ---------------------------------------------------------------------- MPE's own measures


def test_measures_by_hand():
    # agents 0 and 1 in contact (0.2 apart), agent 2 far; landmarks: one under agent 0, one
    # 0.05 from agent 2, one at distance 1 from agent 1 (its nearest)
    positions = [[0.0, 0.0], [0.2, 0.0], [2.0, 2.0]]
    landmarks = [[0.0, 0.0], [2.0, 2.05], [0.2, 1.0]]
    obs = placed(positions, landmarks=landmarks)
    measures = spread.spread_measures(obs, LAYOUT)
    assert measures["collisions"].tolist() == [1.0]  # one pair, counted once
    np.testing.assert_allclose(measures["landmark_distance"], [(0.0 + 0.05 + 1.0) / 3])
    assert measures["occupied_landmarks"].tolist() == [2.0]


def test_the_evaluation_sums_collisions_over_an_episode_and_keeps_the_last_distances():
    from dsmarl.spec import load_spec
    from dsmarl.training.greedy_evaluation import MeasureTally

    task = load_spec(Path(__file__).resolve().parents[2] / "specs/mpe-spread/maddpg.yaml").env
    tally = MeasureTally(task, slots=1)

    class Step:
        def __init__(self, obs, done):
            self.final_observations = obs
            self.done = np.array([done])
            self.shield_terminated = np.array([False])

    touching = placed([[0.0, 0.0], [0.2, 0.0], [2.0, 2.0]], landmarks=[[0.0, 0.0]] * 3)
    apart = placed([[0.0, 0.0], [1.0, 0.0], [2.0, 2.0]], landmarks=[[5.0, 0.0]] * 3)
    for obs, done in ((touching, False), (touching, False), (apart, True), (touching, True)):
        tally.count(Step(obs, done), np.array([True]))
    result = tally.result()
    assert result["collisions"] == (2 + 1) / 2  # 2 in the first episode, 1 in the second
    assert result["occupied_landmarks"] == (0 + 3) / 2  # at each episode's last step
    assert result["landmark_distance"] == pytest.approx((math.sqrt(13) + 0.0) / 2)


def test_the_measures_tell_the_scripted_assignment_from_random_forces():
    """The final evaluation's measures, on the kernel: the scripted greedy assignment ends on
    the landmarks, random forces far from them."""
    from dsmarl.spec import load_spec
    from dsmarl.training.greedy_evaluation import evaluate
    from dsmarl.training.methods import PlainMethod

    spec = load_spec(Path(__file__).resolve().parents[2] / "specs/mpe-spread/maddpg.yaml")
    layout = spec.env.layout()
    rng = np.random.default_rng(0)

    class Policy:
        def __init__(self, act):
            self.act_on = act

        def act(self, observations, sigma=0.0):
            return self.act_on(observations)

    none = PlainMethod(spec)
    scripted = evaluate(Policy(lambda o: greedy_forces(o, layout)), spec.env, none, [], 40, 1)
    random = evaluate(
        Policy(lambda o: rng.uniform(-1, 1, (*o.shape[:2], 2))), spec.env, none, [], 40, 1
    )
    assert scripted["measures"]["landmark_distance"] < 0.1 < random["measures"]["landmark_distance"]
    assert (
        scripted["measures"]["occupied_landmarks"] > 2.5 > random["measures"]["occupied_landmarks"]
    )
    assert scripted["success_rate"] > 0.7 and random["success_rate"] == 0.0
