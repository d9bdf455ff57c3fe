"""Stopped rows (design §5, what each method stores): a shield termination, an absorbed proposal
and a SAILR intervention are never worth more than going on, whatever the task's rewards.

The property: add k to every reward a step returns and k / (1 - gamma) to the target critics'
outputs (where a critic that had learned the shifted task would sit). Then the critic target of
every row that the task itself did not end (continuing, truncated, stopped by the shield, an
overridden proposal, a SAILR intervention) moves by exactly k / (1 - gamma), as a continuing
row's does, and a row the task ended moves by k. Under `stop_target: absorbing` a stopped row's
target is -c whatever k is, so a task whose rewards are all negative makes being stopped pay.

The rows come from the methods themselves (`transitions`) on one hand-made step of five
flocking environments, and the targets from the learners (`critic_targets`), MADDPG and MATD3
with its target smoothing and twin minimum.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dsmarl.envs.step_result import StepResult
from dsmarl.training.methods import Filtered
from dsmarl.training.trainer import Trainer

GAMMA = 0.95
CONTINUING, TRUNCATED, CRASHED, STOPPED = 0, 1, 2, 3  # the environments of the step
MATD3 = {"twin_critics": True, "policy_delay": 2, "target_noise": 0.2}


def _spec(with_changes, tiny_spec, learner: dict, **shield):
    schedule = [
        {"mode": "terminate", "episodes": 40, "band": {"lower": 0.03, "upper": 0.06}},
        {"mode": "intervene", "episodes": 40, "band": {"lower": 0.03, "upper": 0.06}},
    ]
    if shield.get("kind") == "sailr":
        schedule = [{"mode": "intervene", "episodes": 40}]
    return with_changes(
        tiny_spec, spec_version=2, env={"num_envs": 5}, learner={"gamma": GAMMA, **learner},
        shield={"stop_target": "continue", **shield}, schedule=schedule,
    )  # fmt: skip


def _step(trainer: Trainer, mode: str, rewards: np.ndarray):
    """A hand-made step of 5 environments: 0 continues, 1 is truncated, 2 crashed (the task
    ended it), 3 was terminated by the shield (terminate mode) and 4 continues; in intervene
    mode agent 2 of environments 3 and 4 was overridden. Returns the stored rows as a batch."""
    rng = np.random.default_rng(1)
    obs = trainer.observations.copy()
    proposed = rng.uniform(-1, 1, (5, 3, 2)).astype(np.float32)
    applied = proposed.copy()
    overridden = np.zeros((5, 3), dtype=bool)
    unsafe = np.zeros((5, 3, 2), dtype=bool)
    terminate = None
    shield_terminated = np.zeros(5, dtype=bool)
    if mode == "terminate":
        unsafe[STOPPED, 1, 0] = True  # agent 1 judged unsafe: the environment is stopped
        terminate = shield_terminated = np.eye(5, dtype=bool)[STOPPED]
    else:
        overridden[[3, 4], 2] = True
        applied[overridden] = rng.uniform(-1, 1, (2, 2))  # the backup's actions
    done = np.isin(np.arange(5), [TRUNCATED, CRASHED]) | shield_terminated
    crash = np.eye(5, dtype=bool)[CRASHED]
    next_obs = obs + rng.normal(0, 0.05, obs.shape)
    next_obs[shield_terminated] = obs[shield_terminated]  # a terminated state does not move
    result = StepResult(
        observations=next_obs, final_observations=next_obs, rewards=rewards.copy(), done=done,
        success=np.zeros(5, bool), unsafe={"col": crash, "cross": np.zeros(5, bool)},
        agent_unsafe={"col": np.repeat(crash[:, None], 3, 1), "cross": np.zeros((5, 3), bool)},
        truncated=np.eye(5, dtype=bool)[TRUNCATED], shield_terminated=shield_terminated,
        episode_length=np.full(5, 7), outcomes={"out_of_arena": np.zeros(5, bool)},
    )  # fmt: skip
    filtered = Filtered(applied, terminate, overridden, unsafe, absorbed=overridden.copy())
    method = copy.deepcopy(trainer.method)  # the same state for each reward offset
    rows = method.transitions(obs, proposed, filtered, result, mode)
    return {k: np.concatenate([np.asarray(row[k]) for row in rows]) for k in rows[0]}


def _targets(learner, batch: dict, critic_offset: float) -> np.ndarray:
    """The learner's critic targets (n, B) with `critic_offset` added to every target critic's
    output; the smoothing generator rewound so both calls draw the same noise."""
    target = copy.deepcopy(learner)
    target.critic_target.biases[-1].data += critic_offset
    target.smoothing_rng.set_state(learner.smoothing_rng.get_state())
    return target.critic_targets(batch).numpy().astype(np.float64)


def _shift_of_each_row(trainer: Trainer, mode: str, rewards: np.ndarray, k: float):
    plain = _targets(trainer.learner, _step(trainer, mode, rewards), 0.0)
    shifted = _targets(trainer.learner, _step(trainer, mode, rewards + k), k / (1 - GAMMA))
    return shifted - plain  # (n, B)


CASES = {
    "maddpg, DS storing the proposal": ({}, {"intervene_stores": "proposed"}),
    "matd3, DS storing the proposal": (MATD3, {"intervene_stores": "proposed"}),
    "maddpg, DS storing both": ({}, {"intervene_stores": "both", "termination_penalty": 1.5}),
    "matd3, DS storing what was applied": (MATD3, {"intervene_stores": "applied"}),
    "maddpg, SAILR": ({}, {"kind": "sailr"}),
    "matd3, SAILR": (MATD3, {"kind": "sailr"}),
}


@pytest.fixture
def trainers(tiny_spec, change):
    # Built once per test; the examples never change them (each step copies the method).
    return {
        name: Trainer(_spec(change, tiny_spec, case[0], **case[1])) for name, case in CASES.items()
    }


@pytest.mark.parametrize("case", list(CASES))
@settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    k=st.floats(-10, 10, allow_nan=False),
    rewards=st.lists(st.floats(-3, 3, allow_nan=False), min_size=15, max_size=15),
)
def test_no_offset_of_the_rewards_makes_being_stopped_better_or_worse(trainers, case, k, rewards):
    trainer = trainers[case]
    rewards = np.asarray(rewards, dtype=np.float32).reshape(5, 3)
    modes = ["intervene"] if case.endswith("SAILR") else ["terminate", "intervene"]
    for mode in modes:
        shift = _shift_of_each_row(trainer, mode, rewards, k)
        rows = shift.shape[1]
        ended = np.zeros(rows, dtype=bool)
        ended[CRASHED] = True  # the applied row of the crash; a 'both' proposal row follows 5
        expected = np.where(ended, k, k / (1 - GAMMA))
        # float32 targets of size up to ~200: a few ulps
        np.testing.assert_allclose(shift, np.broadcast_to(expected, shift.shape), atol=2e-4)


def test_under_absorbing_a_stopped_row_ignores_the_offset(trainers):
    """The earlier reading, kept by name: the terminated row's target is -c for any k."""
    trainer = trainers["maddpg, DS storing the proposal"]
    absorbing = copy.copy(trainer)
    spec = trainer.spec.model_copy(
        update={"shield": trainer.spec.shield.model_copy(update={"stop_target": "absorbing"})}
    )
    absorbing.method = type(trainer.method)(spec)
    shift = _shift_of_each_row(absorbing, "terminate", np.full((5, 3), -1.0, np.float32), 4.0)
    np.testing.assert_allclose(shift[:, STOPPED], 0.0, atol=1e-6)
    np.testing.assert_allclose(shift[:, CONTINUING], 4.0 / (1 - GAMMA), atol=2e-4)


def test_a_termination_steps_in_place_with_the_lowest_reward_seen(trainers):
    """y = r_floor - c + gamma * Q'(o, s) with s the backup for the agent judged unsafe, the
    others' proposals: checked on the row, and on the target by hand."""
    trainer = trainers["maddpg, DS storing both"]  # termination_penalty 1.5
    rewards = np.array([[-0.5] * 3, [-2.0] * 3, [-0.25] * 3, [5.0] * 3, [-1.0] * 3], np.float32)
    batch = _step(trainer, "terminate", rewards)
    assert batch["stopped"].tolist() == [False, False, False, True, False]
    # the terminated environment's own reward (5.0) is no real step's: the floor is -2.0
    np.testing.assert_array_equal(batch["rewards"][STOPPED], -2.0 - 1.5)
    obs = trainer.observations
    backup = trainer.method.shield.backup(obs[STOPPED : STOPPED + 1])[0]
    np.testing.assert_allclose(batch["stop_actions"][STOPPED, 1], backup[1], rtol=1e-6)
    np.testing.assert_array_equal(
        batch["stop_actions"][STOPPED, [0, 2]], batch["actions"][STOPPED, [0, 2]]
    )
    learner = trainer.learner
    x = torch.cat(
        [torch.as_tensor(obs[STOPPED], dtype=torch.float32).reshape(1, -1),
         torch.as_tensor(batch["stop_actions"][STOPPED], dtype=torch.float32).reshape(1, -1)], 1,
    )  # fmt: skip
    with torch.no_grad():
        by_hand = -3.5 + GAMMA * learner.critic_target(x)[:, 0, 0]
        targets = learner.critic_targets(batch)
    torch.testing.assert_close(targets[:, STOPPED], by_hand, rtol=1e-6, atol=1e-6)
