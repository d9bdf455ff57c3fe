"""The batched learner takes exactly the per-agent reference's steps on the same batches."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from learner_batches import make_batch, one_thread  # noqa: F401  (autouse fixture)

from dsmarl.learners import MATD3, group_grad_norms
from dsmarl.learners.reference import ReferenceMATD3
from dsmarl.spec.learner import LearnerSpec


def _max_difference(learner: MATD3, reference: ReferenceMATD3) -> float:
    worst = 0.0
    n = learner.n_agents
    for i, agent in enumerate(reference.agents):
        pairs = [(agent.actor, learner.actor, i), (agent.actor_target, learner.actor_target, i)]
        for k in range(learner.n_twins):
            pairs.append((agent.critics[k], learner.critic, k * n + i))
            pairs.append((agent.critics_target[k], learner.critic_target, k * n + i))
        for seq, stacked, group in pairs:
            linears = [m for m in seq if isinstance(m, torch.nn.Linear)]
            for lin, w, b in zip(linears, stacked.weights, stacked.biases, strict=True):
                worst = max(worst, (lin.weight.T - w[group]).abs().max().item())
                worst = max(worst, (lin.bias - b[group, 0]).abs().max().item())
    return worst


@pytest.mark.parametrize("algorithm", ["maddpg", "matd3"])
@pytest.mark.parametrize(("grad_clip", "penalty"), [(0.05, 0.0), (None, 0.0), (None, 1e-2)])
def test_batched_update_equals_per_agent_reference(
    algorithm: str, grad_clip: float | None, penalty: float
):
    spec = LearnerSpec(
        algorithm=algorithm, hidden_sizes=(32, 32), grad_clip=grad_clip, tau=0.1,
        actor_preactivation_penalty=penalty,
    )  # fmt: skip
    learner = MATD3(spec, n_agents=3, obs_dim=5, seed=3, action_low=-2.0, action_high=1.5)
    reference = ReferenceMATD3(learner)  # same initial weights and smoothing-noise stream
    assert _max_difference(learner, reference) == 0.0
    rng = np.random.default_rng(0)
    clipped = False
    for _ in range(6):
        batch = make_batch(rng)
        learner.update(batch)
        reference.update(batch)
        if grad_clip is not None:
            norms = group_grad_norms(list(learner.critic.parameters()), learner.critic.groups)
            # the stored gradients are the clipped ones: at most the clip, and some at it
            assert bool((norms <= grad_clip * 1.0001).all())
            clipped |= bool((norms > grad_clip * 0.99).any())
    assert grad_clip is None or clipped
    assert learner.actor_steps == 6 // learner.policy_delay
    assert _max_difference(learner, reference) < 1e-5


@pytest.mark.parametrize("algorithm", ["maddpg", "matd3"])
@pytest.mark.parametrize("masked", [False, True])
def test_credit_fields_equal_the_per_agent_reference(algorithm: str, masked: bool):
    """Rows where agents were overridden (design §5): each agent's own slot, absorption and loss
    mask, taken by the batched learner as the textbook per-agent learner takes them."""
    spec = LearnerSpec(
        algorithm=algorithm, hidden_sizes=(32, 32), grad_clip=None, tau=0.1,
        actor_preactivation_penalty=1e-2,
    )  # fmt: skip
    learner = MATD3(spec, n_agents=3, obs_dim=5, seed=3)
    reference = ReferenceMATD3(learner)
    rng = np.random.default_rng(1)
    for _ in range(6):
        batch = make_batch(rng)
        absorbed = rng.random((64, 3)) < 0.3
        batch["absorbed"] = absorbed
        batch["own_actions"] = np.where(
            absorbed[:, :, None], rng.uniform(-1, 1, (64, 3, 2)), batch["actions"]
        ).astype(np.float32)
        if masked:
            batch["learns"] = rng.random((64, 3)) < 0.6
        learner.update(batch)
        reference.update(batch)
    assert _max_difference(learner, reference) < 1e-5
