"""MADDPG / MATD3 with all agents' networks batched, SAILR's cost critic, replay buffer, noise.

learner = MATD3(spec.learner, n_agents=3, obs_dim=15, seed=0)
actions = learner.act(observations, sigma=exploration_sigma(spec.learner.noise, episodes))
buffer.add(obs=..., actions=..., rewards=..., next_obs=..., terminal=...)
losses = learner.update(buffer.sample(spec.learner.batch_size, rng))
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

# Names load on first use (PEP 562), so that the replay buffer's field list and other numpy-only
# parts can be imported without torch (`dsmarl spec validate` never imports it).
_HOMES = {
    "ReplayBuffer": "buffer",
    "cost_fields": "buffer",
    "credit_fields": "buffer",
    "CostCritic": "cost_critic",
    "DeviceError": "errors",
    "NonFiniteError": "errors",
    "MADDPG": "matd3",
    "MATD3": "matd3",
    "Batch": "matd3",
    "learner_class": "matd3",
    "resolve_device": "setup",
    "StackedMLP": "networks",
    "clip_group_grad_norms_": "networks",
    "group_grad_norms": "networks",
    "add_gaussian_noise": "noise",
    "exploration_sigma": "noise",
}

if TYPE_CHECKING:
    from dsmarl.learners.buffer import ReplayBuffer, cost_fields, credit_fields
    from dsmarl.learners.cost_critic import CostCritic
    from dsmarl.learners.errors import DeviceError, NonFiniteError
    from dsmarl.learners.matd3 import MADDPG, MATD3, Batch, learner_class
    from dsmarl.learners.networks import StackedMLP, clip_group_grad_norms_, group_grad_norms
    from dsmarl.learners.noise import add_gaussian_noise, exploration_sigma
    from dsmarl.learners.setup import resolve_device


def __getattr__(name: str) -> Any:
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_HOMES[name]}"), name)


__all__ = [
    "MADDPG",
    "MATD3",
    "Batch",
    "CostCritic",
    "DeviceError",
    "NonFiniteError",
    "ReplayBuffer",
    "StackedMLP",
    "add_gaussian_noise",
    "clip_group_grad_norms_",
    "cost_fields",
    "credit_fields",
    "exploration_sigma",
    "group_grad_norms",
    "learner_class",
    "resolve_device",
]
