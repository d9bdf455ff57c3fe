"""SAILR's cost critic (design §7): its TD targets, that it learns, and that each agent's critic
reads only its own observation and action."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from learner_batches import make_batch, one_thread  # noqa: F401  (autouse fixture)

from dsmarl.learners import CostCritic, NonFiniteError


def _critic(hidden=(16, 16), gamma=0.5) -> CostCritic:
    return CostCritic(3, 5, 2, hidden, lr=1e-3, gamma=gamma, tau=0.01, grad_clip=0.5, seed=0)


def _cost_batch(rng: np.random.Generator, size: int) -> dict[str, np.ndarray]:
    batch = make_batch(rng, size=size)
    batch["cost"] = (rng.random((size, 3)) < 0.3).astype(np.float32)
    batch["next_backup_actions"] = rng.uniform(-1, 1, (size, 3, 2)).astype(np.float32)
    return batch


def test_targets_bootstrap_through_the_backup_except_at_the_end_of_an_episode():
    critic = _critic()
    rng = np.random.default_rng(0)
    batch = _cost_batch(rng, 32)
    batch["terminal"][:2] = [True, False]
    t = {k: torch.as_tensor(v, dtype=torch.float32) for k, v in batch.items()}
    y = critic.td_targets(
        t["cost"], t["next_obs"], t["next_backup_actions"], (1 - t["terminal"]).unsqueeze(1)
    )
    with torch.no_grad():
        q_next = critic.values(t["next_obs"], t["next_backup_actions"], target=True)
    assert torch.equal(y[0], t["cost"][0])  # terminal: no bootstrap
    assert torch.allclose(y[1], t["cost"][1] + 0.5 * q_next[1])


def test_it_learns_and_each_agent_reads_only_its_own_pair():
    critic = _critic()
    batch = _cost_batch(np.random.default_rng(0), 32)
    assert critic.evaluate(batch["obs"], batch["actions"]).shape == (32, 3)
    first = critic.learn(batch)
    for _ in range(30):
        last = critic.learn(batch)
    assert last < first
    changed = batch["obs"].copy()
    changed[:, 1] += 10
    after = critic.evaluate(changed, batch["actions"])
    assert np.array_equal(after[:, 0], critic.evaluate(batch["obs"], batch["actions"])[:, 0])
    assert not np.array_equal(after[:, 1], critic.evaluate(batch["obs"], batch["actions"])[:, 1])


def test_a_non_finite_cost_raises_before_the_step():
    critic = _critic(hidden=(8,))
    batch = _cost_batch(np.random.default_rng(0), 16)
    batch["cost"][:] = np.inf
    before = [p.detach().clone() for p in critic.net.parameters()]
    with pytest.raises(NonFiniteError, match="cost_loss"):
        critic.learn(batch)
    assert all(torch.equal(a, b) for a, b in zip(before, critic.net.parameters(), strict=True))
