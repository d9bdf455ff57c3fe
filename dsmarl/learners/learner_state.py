"""A learner's checkpoint: everything needed to continue exactly (networks, targets,
optimizers, step counters and random streams), as the mixin MATD3 inherits."""

from __future__ import annotations

import copy
import warnings
from collections.abc import Mapping

import torch


class LearnerCheckpoint:
    """state_dict / load_state_dict of a MATD3-shaped learner (dsmarl.learners.matd3)."""

    def state_dict(self) -> dict[str, object]:
        """Everything needed to continue exactly: networks, targets, optimizers, counters, RNGs."""
        state: dict[str, object] = {
            "shape": (self.n_agents, self.obs_dim, self.action_dim, self.n_twins),
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
            "critic_steps": self.critic_steps,
            "actor_steps": self.actor_steps,
            "np_rng": copy.deepcopy(self.np_rng.bit_generator.state),
            "smoothing_rng": self.smoothing_rng.get_state(),
        }
        return copy.deepcopy(state)  # a snapshot, not views of the live tensors

    def load_state_dict(self, state: Mapping[str, object]) -> None:
        shape = (self.n_agents, self.obs_dim, self.action_dim, self.n_twins)
        if tuple(state["shape"]) != shape:
            raise ValueError(f"checkpoint shape {tuple(state['shape'])} != learner shape {shape}")
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.actor_target.load_state_dict(state["actor_target"])
        self.critic_target.load_state_dict(state["critic_target"])
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.critic_optimizer.load_state_dict(state["critic_optimizer"])
        self.critic_steps = int(state["critic_steps"])
        self.actor_steps = int(state["actor_steps"])
        self.np_rng.bit_generator.state = copy.deepcopy(state["np_rng"])
        self._set_smoothing_state(state["smoothing_rng"])

    def _set_smoothing_state(self, saved: torch.Tensor) -> None:
        """The target-smoothing generator's state; one saved on another kind of device (a CUDA
        generator's state is not a CPU one's) seeds this device's generator from it instead."""
        try:
            self.smoothing_rng.set_state(saved)
        except RuntimeError:
            warnings.warn(
                f"the checkpoint's target-smoothing generator belongs to another kind of device; "
                f"the run continues on {self.device} with one seeded from it (its numbers are "
                "not an uninterrupted run's)",
                RuntimeWarning,
                stacklevel=3,
            )
            seed = int.from_bytes(bytes(saved.to(torch.uint8).tolist())[:8], "little") >> 1
            self.smoothing_rng.manual_seed(seed)
