"""What the replay buffer stores in each shield mode (design §5), and when targets bootstrap."""

import numpy as np
import pytest

from dsmarl.training.trainer import Trainer

ALWAYS_UNSAFE = [
    {"name": "col", "metric": "obstacle_clearance", "threshold": {"initial": 100.0}},
    {"name": "cross", "metric": "agent_clearance", "threshold": {"initial": 100.0}},
]


def test_terminate_mode_stores_the_proposal_as_terminal_with_the_penalty(tiny_spec, change):
    spec = change(
        tiny_spec,
        shield={"categories": ALWAYS_UNSAFE, "termination_penalty": 2.5},
        schedule=[{"mode": "terminate", "episodes": 40, "band": {"lower": 0.1, "upper": 0.2}}],
    )
    trainer = Trainer(spec)
    before = trainer.observations.copy()
    replay_actions_expected = trainer.learner.act(before, 0.3)  # noise stream is replayed below
    trainer = Trainer(spec)
    trainer.step()
    rows = {k: v[: spec.env.num_envs] for k, v in trainer.buffer.data.items()}
    assert rows["terminal"].all()
    np.testing.assert_allclose(rows["rewards"], -2.5)
    np.testing.assert_allclose(rows["actions"], replay_actions_expected, atol=1e-6)
    # The state did not move: the next observation is the one the action was proposed from.
    np.testing.assert_allclose(rows["next_obs"], before, atol=1e-6)
    assert trainer.counters.shield_terminations == spec.env.num_envs


def test_intervene_mode_applied_stores_the_backup_action(tiny_spec, change):
    spec = change(
        tiny_spec,
        shield={"categories": ALWAYS_UNSAFE},
        schedule=[{"mode": "intervene", "episodes": 40, "band": {"lower": 0.1, "upper": 0.2}}],
    )
    trainer = Trainer(spec)
    before = trainer.observations.copy()
    trainer.step()
    rows = {k: v[: spec.env.num_envs] for k, v in trainer.buffer.data.items()}
    backup = trainer.method.shield.backup(before)
    np.testing.assert_allclose(rows["actions"], backup, atol=1e-6)
    assert "absorbed" not in rows and "own_actions" not in rows


def test_intervene_mode_proposed_stores_an_absorbing_penalised_proposal(tiny_spec, change):
    spec = change(
        tiny_spec,
        shield={"categories": ALWAYS_UNSAFE, "intervene_stores": "proposed"},
        schedule=[{"mode": "intervene", "episodes": 40, "band": {"lower": 0.1, "upper": 0.2}}],
    )
    expected = Trainer(spec)
    proposed = expected.learner.act(expected.observations, 0.3)
    before = expected.observations.copy()
    trainer = Trainer(spec)
    trainer.step()
    rows = {k: v[: spec.env.num_envs] for k, v in trainer.buffer.data.items()}
    # Every agent was overridden: each one's own slot holds its proposal, absorbing with the
    # crash penalty, beside the actions the others applied (the backup's).
    np.testing.assert_allclose(rows["own_actions"], proposed, atol=1e-6)
    np.testing.assert_allclose(rows["actions"], trainer.method.shield.backup(before), atol=1e-6)
    assert rows["absorbed"].all()
    np.testing.assert_allclose(rows["rewards"], -spec.env.reward.crash)
    assert not rows["terminal"].any()  # the episode goes on; only the agent's learner absorbs


@pytest.mark.parametrize("mode", ["none", "intervene"])
def test_time_limit_truncation_is_not_terminal(tiny_spec, change, mode):
    spec = change(
        tiny_spec,
        env={"max_steps": 1},
        schedule=[
            {
                "mode": mode,
                "episodes": 40,
                "band": {"lower": 0.1, "upper": 0.2} if mode != "none" else None,
            }
        ],
    )
    trainer = Trainer(spec)
    env = trainer.env
    results = []
    real_step = env.step
    env.step = lambda *args, **kwargs: results.append(real_step(*args, **kwargs)) or results[-1]
    trainer.step()
    result = results[0]
    rows = {k: v[: env.num_envs] for k, v in trainer.buffer.data.items()}
    assert result.done.all()  # every episode ended after its one step
    assert result.truncated.any()
    # Truncated ones bootstrap (terminal false); those that crashed or left do not.
    np.testing.assert_array_equal(rows["terminal"], ~result.truncated)
    np.testing.assert_array_equal(
        result.truncated,
        ~(result.success | result.unsafe_col | result.unsafe_cross | result.out_of_arena),
    )


def test_a_crash_is_terminal(tiny_spec, change):
    spec = change(tiny_spec, schedule=[{"mode": "none", "episodes": 40}], shield={"kind": "none"})
    trainer = Trainer(spec)
    state = trainer.env.get_state()
    # Put agent 0 of environment 0 just short of obstacle 0's surface, flying at it.
    center, radius = state["obstacle_centers"][0, 0], state["obstacle_radii"][0, 0]
    gap = radius + spec.env.agent_radius + 0.02
    state["positions"][0, 0] = center - np.array([gap, 0.0])
    state["velocities"][0, 0] = np.array([spec.env.max_speed, 0.0])
    trainer.env.set_state(state)
    trainer.observations = trainer.env.observe()
    trainer.step()
    rows = {k: v[: spec.env.num_envs] for k, v in trainer.buffer.data.items()}
    assert rows["terminal"][0]
    assert trainer.counters.unsafe_episodes >= 1
    assert rows["rewards"][0, 0] < -spec.env.reward.crash / 2
