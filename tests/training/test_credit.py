"""Credit where it happened (design §5): at a step where agent 2 is overridden and agents 0 and 1
are not, each agent's critic and actor learn from the transition that agent lived.

One flocking environment, three agents, MADDPG. The rows a method stores for that step become a
batch; for each agent the test builds by hand the joint action its critic must see and its TD
target, evaluates the critic on them, and compares the resulting loss with the learner's own
per-agent loss (`critic_losses`, `actor_losses`: what `update` minimises). At random weights two
different joint actions or targets give different losses, so the comparison pins both.

    agent 0, 1 (not overridden): (o, [a0, a1, b2]) -> r_i + gamma * (1 - d) * Q'_i(o', mu'(o'))
    agent 2 (overridden), proposed / SAILR: (o, [a0, a1, p2]) -> -penalty (absorbing)
    agent 2, both: that row, and also (o, [a0, a1, b2]) -> r_2 + gamma * ... (what happened)

with a_i the agents' applied actions, b2 the backup's action that agent 2 applied and p2 its
proposal. Every actor loss takes the others' applied actions.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dsmarl.training.methods import Filtered
from dsmarl.training.trainer import Trainer

OVERRIDDEN = np.array([[False, False, True]])
GAMMA = 0.95


@pytest.fixture
def one_env(tiny_spec, change):
    def build(**shield):
        schedule = [{"mode": "intervene", "episodes": 40}]
        if shield.get("kind", "dynamic") == "dynamic":
            schedule[0]["band"] = {"lower": 0.1, "upper": 0.2}
        return change(
            tiny_spec, env={"num_envs": 1}, shield=shield, schedule=schedule,
            learner={"gamma": GAMMA},
        )  # fmt: skip

    return build


def _step_with_agent_2_overridden(trainer: Trainer):
    """One real environment step in which agent 2 applies a backup action b2 instead of its
    proposal p2; the stored rows, stacked as a batch, and the step's pieces."""
    rng = np.random.default_rng(0)
    obs = trainer.observations.copy()
    proposed = rng.uniform(-1, 1, (1, 3, 2)).astype(np.float32)
    applied = proposed.copy()
    applied[0, 2] = [-0.25, 0.5]  # b2: what the backup made agent 2 do
    filtered = Filtered(applied, None, OVERRIDDEN.copy(), absorbed=OVERRIDDEN.copy())
    result = trainer.env.step(applied)
    rows = trainer.method.transitions(obs, proposed, filtered, result, "intervene")
    batch = {k: np.concatenate([np.asarray(row[k]) for row in rows]) for k in rows[0]}
    return batch, obs, proposed, applied, result


def _q(net, obs: np.ndarray, joint: np.ndarray, agent: int) -> torch.Tensor:
    """Critic `agent`'s value (B,) on an explicit joint input (obs (B, n, D), joint (B, n, A))."""
    size = obs.shape[0]
    x = torch.cat(
        [torch.as_tensor(obs, dtype=torch.float32).reshape(size, -1),
         torch.as_tensor(joint, dtype=torch.float32).reshape(size, -1)], dim=1,
    )  # fmt: skip
    return net(x, groups=slice(agent, agent + 1))[0, :, 0]


def _bootstrapped_target(learner, result, agent: int) -> torch.Tensor:
    """r_i + gamma * (1 - d) * Q'_i(o', mu'(o')) for the real next observation."""
    next_obs = result.final_observations
    with torch.no_grad():
        mu_next = learner.target_actions(torch.as_tensor(next_obs, dtype=torch.float32))
        q_next = _q(learner.critic_target, next_obs, mu_next.numpy(), agent)
    not_done = 1.0 - float(result.done[0] and not result.truncated[0])
    return (
        torch.as_tensor(result.rewards[:, agent], dtype=torch.float32) + GAMMA * not_done * q_next
    )


def _actor_loss_by_hand(learner, obs: np.ndarray, applied: np.ndarray, agent: int) -> float:
    """-Q_i(o, a_1..mu_i(o_i)..a_n) with the others' applied actions (one row)."""
    with torch.no_grad():
        mu = learner.act(obs, sigma=0.0)
        joint = applied.copy()
        joint[:, agent] = mu[:, agent]
        return float(-_q(learner.critic, obs, joint, agent).mean())


def _expected_rows(stores: str) -> dict[int, list[str]]:
    """Which (joint action, target) pairs enter each agent's critic loss."""
    if stores == "both":
        return {0: ["applied"], 1: ["applied"], 2: ["applied", "proposal"]}
    return {0: ["applied"], 1: ["applied"], 2: ["proposal"]}


@pytest.mark.parametrize(
    ("shield", "penalty"),
    [
        ({"intervene_stores": "proposed"}, 10.0),  # the flocking task's crash penalty
        ({"intervene_stores": "both", "proposal_penalty": 3.0}, 3.0),
        ({"kind": "sailr", "sailr": {"intervention_penalty": 7.0}}, 7.0),
    ],
    ids=["proposed", "both", "sailr"],
)
def test_each_agent_learns_from_the_transition_it_lived(one_env, shield, penalty):
    spec = one_env(**shield)
    stores = shield.get("intervene_stores", "proposed")
    trainer = Trainer(spec)
    learner = trainer.learner
    batch, obs, proposed, applied, result = _step_with_agent_2_overridden(trainer)
    assert len(batch["obs"]) == (2 if stores == "both" else 1)

    with_proposal = applied.copy()
    with_proposal[0, 2] = proposed[0, 2]
    pairs = {
        # (the joint action agent i's critic sees, its target)
        "applied": lambda i: (applied, _bootstrapped_target(learner, result, i)),
        "proposal": lambda i: (with_proposal, torch.tensor([-penalty])),
    }
    with torch.no_grad():
        losses = learner.critic_losses(batch)[0]  # MADDPG: one critic per agent
        actor_losses = learner.actor_losses(batch)
    for agent, names in _expected_rows(stores).items():
        squared = []
        for name in names:
            joint, target = pairs[name](agent)
            with torch.no_grad():
                squared.append((_q(learner.critic, obs, joint, agent) - target).pow(2))
        by_hand = torch.cat(squared).mean()
        assert float(losses[agent]) == pytest.approx(float(by_hand), rel=1e-5), agent

    # The actors: every agent's objective reads the others' applied actions.
    for agent in range(3):
        by_hand = _actor_loss_by_hand(learner, obs, applied, agent)
        assert float(actor_losses[agent]) == pytest.approx(by_hand, rel=1e-5), agent


def test_a_row_that_only_the_overridden_learn_from_leaves_the_others_losses(one_env):
    """'both': the proposal row enters agent 2's losses only; agents 0 and 1 learn from what
    happened exactly as if the row were not there."""
    trainer = Trainer(one_env(intervene_stores="both"))
    batch, *_ = _step_with_agent_2_overridden(trainer)
    np.testing.assert_array_equal(batch["learns"], [[True, True, True], [False, False, True]])
    applied_only = {k: v[:1] for k, v in batch.items()}
    with torch.no_grad():
        both = trainer.learner.critic_losses(batch)[0]
        alone = trainer.learner.critic_losses(applied_only)[0]
    torch.testing.assert_close(both[:2], alone[:2], rtol=1e-6, atol=0)
    assert abs(float(both[2] - alone[2])) > 1e-3 * float(alone[2])


def test_terminate_mode_is_unchanged_by_the_storage_rule(tiny_spec, change):
    """A shield termination ends the episode for everyone: each stored row is the proposal,
    terminal, with the termination penalty, whatever intervene mode stores."""
    rows = {}
    for stores in ("applied", "proposed", "both"):
        spec = change(
            tiny_spec, env={"num_envs": 1},
            shield={"intervene_stores": stores, "termination_penalty": 2.0,
                    "categories": [{"name": "col", "metric": "obstacle_clearance",
                                    "threshold": {"initial": 100.0}}]},
            schedule=[{"mode": "terminate", "episodes": 40, "band": {"lower": 0.1, "upper": 0.2}},
                      {"mode": "intervene", "episodes": 40, "band": {"lower": 0.1, "upper": 0.2}}],
        )  # fmt: skip
        trainer = Trainer(spec)
        trainer.step()
        rows[stores] = {k: v[:1].copy() for k, v in trainer.buffer.data.items()}
    for stores in ("proposed", "both"):
        for name in ("obs", "actions", "rewards", "next_obs", "terminal"):
            np.testing.assert_array_equal(rows[stores][name], rows["applied"][name])
        np.testing.assert_array_equal(rows[stores]["own_actions"], rows[stores]["actions"])
        assert not rows[stores]["absorbed"].any()
    assert rows["applied"]["terminal"].all()
    np.testing.assert_array_equal(rows["applied"]["rewards"], -2.0)
