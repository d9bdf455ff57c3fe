"""MADDPG / MATD3 with all agents' networks batched, SAILR's cost critic, replay buffer, noise.

learner = MATD3(spec.learner, n_agents=3, obs_dim=15, seed=0)
actions = learner.act(observations, sigma=exploration_sigma(spec.learner.noise, episodes))
buffer.add(obs=..., actions=..., rewards=..., next_obs=..., terminal=...)
losses = learner.update(buffer.sample(spec.learner.batch_size, rng))
"""

from dsmarl.learners.buffer import ReplayBuffer, sailr_fields
from dsmarl.learners.cost_critic import CostCritic
from dsmarl.learners.errors import DeviceError, NonFiniteError
from dsmarl.learners.matd3 import MADDPG, MATD3, Batch, learner_class, resolve_device
from dsmarl.learners.networks import StackedMLP, clip_group_grad_norms_, group_grad_norms
from dsmarl.learners.noise import add_gaussian_noise, exploration_sigma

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
    "exploration_sigma",
    "group_grad_norms",
    "learner_class",
    "resolve_device",
    "sailr_fields",
]
