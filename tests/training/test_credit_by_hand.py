"""Credit by hand, for MADDPG and MATD3 under both readings of a stopped row (design §5, credit).

Two flocking environments, three agents: in environment 0 agent 2 is overridden (the backup's
action b2 applied in place of its proposal p2), in environment 1 nobody is. The target networks
are moved away from the online ones first, so that a target computed with an online network
differs from the right one. For every agent i and every critic k (MATD3: both twins) the test
builds by hand, from the step itself and the networks' weights, the rows that must enter agent
i's losses, the joint action critic k sees on each, and its target:

    agents 0, 1: both environments' applied rows, (o, a) -> r_i + gamma (1 - d) min_k Q'_ik(o', a~')
    agent 2:     environment 1's applied row; for environment 0
                   proposed, SAILR: (o, [a0, a1, p2]), target -c (absorbing) or
                                    r_2 - c + gamma (1 - d) min_k Q'_2k(o', a~') (continue)
                   both:            the applied row (o, [a0, a1, b2]) and that proposal row

with a~' = clip(mu'(o') + clip(eps, -c, c)) from the target actors (MATD3's smoothing noise eps
drawn from a copy of the learner's generator in the order the learner draws it), and each
agent's actor loss the mean over its own rows of -Q_i1(o, a_1..mu_i(o_i)..a_n). Because the two
environments differ, a mean over the wrong rows (an actor ignoring `learns`) shows, and a
critic input with the proposal in one twin's slot only shows in the other twin's loss.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dsmarl.training.methods import Filtered
from dsmarl.training.trainer import Trainer

GAMMA = 0.95
OVERRIDDEN = np.array([[False, False, True], [False, False, False]])
LEARNERS = {
    "maddpg": {},
    "matd3": {"twin_critics": True, "policy_delay": 1, "target_noise": 0.2},
}
SHIELDS = {
    "proposed": ({"intervene_stores": "proposed"}, 10.0),  # the flocking task's crash penalty
    "both": ({"intervene_stores": "both", "proposal_penalty": 3.0}, 3.0),
    "sailr": ({"kind": "sailr", "sailr": {"intervention_penalty": 7.0}}, 7.0),
}


def _trainer(tiny_spec, change, learner: str, shield: str, stop_target: str) -> Trainer:
    settings, _ = SHIELDS[shield]
    schedule = [{"mode": "intervene", "episodes": 40}]
    if settings.get("kind", "dynamic") == "dynamic":
        schedule[0]["band"] = {"lower": 0.1, "upper": 0.2}
    spec = change(
        tiny_spec, spec_version=2, env={"num_envs": 2}, schedule=schedule,
        learner={"gamma": GAMMA, **LEARNERS[learner]},
        shield={**settings, "stop_target": stop_target},
    )  # fmt: skip
    assert spec.learner.actor_preactivation_penalty == 0  # the actor loss by hand has none
    trainer = Trainer(spec)
    generator = torch.Generator().manual_seed(7)
    with torch.no_grad():  # the targets away from the online networks
        for net in (trainer.learner.actor_target, trainer.learner.critic_target):
            for p in net.parameters():
                p.add_(torch.randn(p.shape, generator=generator), alpha=0.3)
    return trainer


def _step(trainer: Trainer):
    rng = np.random.default_rng(0)
    obs = trainer.observations.copy()
    proposed = rng.uniform(-1, 1, (2, 3, 2)).astype(np.float32)
    applied = proposed.copy()
    applied[0, 2] = [-0.25, 0.5]  # b2
    filtered = Filtered(applied, None, OVERRIDDEN.copy(), absorbed=OVERRIDDEN.copy())
    result = trainer.env.step(applied)
    rows = trainer.method.transitions(obs, proposed, filtered, result, "intervene")
    batch = {k: np.concatenate([np.asarray(row[k]) for row in rows]) for k in rows[0]}
    return batch, obs, proposed, applied, result


def _t(array) -> torch.Tensor:
    return torch.as_tensor(np.asarray(array), dtype=torch.float32)


def _q(net, critic: int, obs, joint) -> torch.Tensor:
    """Critic group `critic`'s value (B,) on explicit inputs, one network applied by hand."""
    x = torch.cat([_t(obs).reshape(len(obs), -1), _t(joint).reshape(len(obs), -1)], dim=1)
    for layer, (w, b) in enumerate(net.layers):
        x = x @ w[critic] + b[critic]
        if layer < len(net.layers) - 1:
            x = torch.relu(x)
    return x[:, 0]


def _mu(learner, net, obs) -> torch.Tensor:
    """The actors of `net` applied by hand: (B, n, A) in the action bounds."""
    out = []
    for agent in range(learner.n_agents):
        x = _t(obs)[:, agent]
        for layer, (w, b) in enumerate(net.layers):
            x = x @ w[agent] + b[agent]
            if layer < len(net.layers) - 1:
                x = torch.relu(x)
        out.append(learner._center + learner._half * torch.tanh(x))
    return torch.stack(out, dim=1)


def _targets_by_hand(learner, rows_next_obs, generator) -> torch.Tensor:
    """min_k Q'_ik(o', a~') (n, B) for the batch's next observations, in batch order."""
    next_actions = _mu(learner, learner.actor_target, rows_next_obs)
    if learner.target_noise > 0:
        eps = torch.randn(next_actions.shape, generator=generator) * learner.target_noise
        clip = learner.spec.target_noise_clip
        next_actions = (next_actions + eps.clamp(-clip, clip)).clamp(learner._low, learner._high)
    n = learner.n_agents
    per_agent = []
    for i in range(n):
        twins = [
            _q(learner.critic_target, k * n + i, rows_next_obs, next_actions)
            for k in range(learner.n_twins)
        ]
        per_agent.append(torch.stack(twins).amin(dim=0))
    return torch.stack(per_agent)


@pytest.mark.parametrize("stop_target", ["absorbing", "continue"])
@pytest.mark.parametrize("shield", list(SHIELDS))
@pytest.mark.parametrize("learner_name", list(LEARNERS))
def test_each_agent_and_twin_learns_from_the_transition_it_lived(
    tiny_spec, change, learner_name, shield, stop_target
):
    trainer = _trainer(tiny_spec, change, learner_name, shield, stop_target)
    learner = trainer.learner
    batch, obs, proposed, applied, result = _step(trainer)
    _, penalty = SHIELDS[shield]
    both = shield == "both"
    # the rows in batch order: env 0 applied, env 1 applied, and with 'both' env 0's proposal
    envs = [0, 1, 0] if both else [0, 1]
    assert len(batch["obs"]) == len(envs)
    generator = torch.Generator()
    generator.set_state(learner.smoothing_rng.get_state())
    with torch.no_grad():
        q_next = _targets_by_hand(learner, result.final_observations[envs], generator)
        losses = learner.critic_losses(batch)  # (K, n)
        actor_losses = learner.actor_losses(batch)
    with_proposal = applied.copy()
    with_proposal[0, 2] = proposed[0, 2]

    def row(env: int, agent: int, proposal: bool):
        """(joint action, target) of one of agent's rows."""
        reward = float(result.rewards[env, agent])
        index = 2 if proposal and both else envs.index(env)
        not_done = 1.0 - float(result.done[env] and not result.truncated[env])
        follow = GAMMA * not_done * q_next[agent, index]
        if not proposal:
            return applied[env], reward + follow
        if stop_target == "absorbing":
            return with_proposal[0], torch.tensor(-penalty)
        return with_proposal[0], reward - penalty + follow

    rows_of = {0: [(0, False), (1, False)], 1: [(0, False), (1, False)]}
    rows_of[2] = [(0, False), (0, True), (1, False)] if both else [(0, True), (1, False)]
    n = learner.n_agents
    for agent in range(n):
        joints = np.stack([row(env, agent, p)[0] for env, p in rows_of[agent]])
        targets = torch.stack([torch.as_tensor(row(env, agent, p)[1]) for env, p in rows_of[agent]])
        states = obs[[env for env, _ in rows_of[agent]]]
        for twin in range(learner.n_twins):
            with torch.no_grad():
                by_hand = (_q(learner.critic, twin * n + agent, states, joints) - targets).pow(2)
            assert float(losses[twin, agent]) == pytest.approx(float(by_hand.mean()), rel=1e-5), (
                agent, twin,
            )  # fmt: skip
        # the actor: the others' applied actions, its own rows only (env 0 and env 1 each once,
        # and with 'both' env 0 twice for agent 2)
        mu = _mu(learner, learner.actor, obs)
        with torch.no_grad():
            values = []
            for env, _ in rows_of[agent]:
                joint = _t(applied[env : env + 1]).clone()
                joint[0, agent] = mu[env, agent]
                values.append(-_q(learner.critic, agent, obs[env : env + 1], joint)[0])
        by_hand = float(torch.stack(values).mean())
        assert float(actor_losses[agent]) == pytest.approx(by_hand, rel=1e-5), agent
