"""SAILR's cost critic (design §7): each agent's local Q_c(o_i, a_i) of the backup policy.

    Q_c(o_i, a_i) <- c_i + cost_gamma * (1 - terminal) * Q_c'(o'_i, backup(o'_i))

It learns from the actions that were applied and the real end of the episode (SAILR's absorbing
rows are the policy learner's view, not the cost critic's). The backup actions at o' come with
the batch (the shield computes them); this module knows nothing of the shield. SAILR (its method
in dsmarl.training.methods owns this critic) intervenes where
Q_c(o_i, a_i) - Q_c(o_i, backup(o_i)) > eta.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence

import numpy as np
import torch

from dsmarl.learners.errors import NonFiniteError
from dsmarl.learners.networks import StackedMLP, clip_group_grad_norms_


class CostCritic:
    """n stacked local cost critics, their Polyak targets and one Adam for all of them."""

    def __init__(
        self,
        n_agents: int,
        obs_dim: int,
        action_dim: int,
        hidden_sizes: Sequence[int],
        *,
        lr: float,
        gamma: float,
        tau: float,
        grad_clip: float | None,
        seed: int,
        device: torch.device | str = "cpu",
    ) -> None:
        self.n_agents, self.gamma, self.tau, self.grad_clip = n_agents, gamma, tau, grad_clip
        self.device = torch.device(device)
        generator = torch.Generator().manual_seed(seed)
        self.net = StackedMLP(n_agents, obs_dim + action_dim, hidden_sizes, 1, generator=generator)
        self.net.to(self.device)
        self.target = copy.deepcopy(self.net).requires_grad_(False)
        self.optimizer = torch.optim.Adam(self.net.parameters(), lr=lr)

    def values(
        self, obs: torch.Tensor, actions: torch.Tensor, target: bool = False
    ) -> torch.Tensor:
        """obs (B, n, D), actions (B, n, A) -> Q_c (B, n), each agent's critic on its own pair."""
        net = self.target if target else self.net
        x = torch.cat([obs, actions], dim=-1).transpose(0, 1)  # (n, B, D + A)
        return net(x).squeeze(-1).transpose(0, 1)

    @torch.no_grad()
    def evaluate(self, observations: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Each agent's Q_c(o_i, a_i) (B, n) for observations (B, n, D) and actions (B, n, A)."""
        obs = torch.as_tensor(observations, dtype=torch.float32, device=self.device)
        act = torch.as_tensor(actions, dtype=torch.float32, device=self.device)
        return self.values(obs, act).cpu().numpy()

    def learn(self, batch: Mapping[str, np.ndarray]) -> float:
        """One update on a replay batch (obs, actions applied, cost, next_obs,
        next_backup_actions, terminal); returns the loss averaged over agents."""
        t = {
            k: torch.as_tensor(batch[k], dtype=torch.float32, device=self.device)
            for k in ("obs", "actions", "cost", "next_obs", "next_backup_actions", "terminal")
        }
        loss = self.update(
            t["obs"], t["actions"], t["cost"], t["next_obs"], t["next_backup_actions"],
            (1.0 - t["terminal"]).unsqueeze(1),
        )  # fmt: skip
        return float(loss) / self.n_agents

    def td_targets(
        self,
        cost: torch.Tensor,
        next_obs: torch.Tensor,
        next_backup_actions: torch.Tensor,
        not_done: torch.Tensor,
    ) -> torch.Tensor:
        """y_c (B, n) = c + cost_gamma * (1 - terminal) * Q_c'(o', backup(o'))."""
        with torch.no_grad():
            q_next = self.values(next_obs, next_backup_actions, target=True)
            return cost + self.gamma * not_done * q_next

    def update(
        self,
        obs: torch.Tensor,
        actions: torch.Tensor,
        cost: torch.Tensor,
        next_obs: torch.Tensor,
        next_backup_actions: torch.Tensor,
        not_done: torch.Tensor,
    ) -> torch.Tensor:
        """One gradient step on the TD error (mean over the batch, summed over agents), then Polyak.

        Returns the loss (summed over agents) before the step; raises NonFiniteError before stepping
        if it is NaN or infinite.
        """
        y = self.td_targets(cost, next_obs, next_backup_actions, not_done)
        loss = (self.values(obs, actions) - y).pow(2).mean(dim=0).sum()
        if not bool(torch.isfinite(loss)):
            raise NonFiniteError(f"cost_loss is {loss.item()}; cost critic not updated")
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if self.grad_clip is not None:
            clip_group_grad_norms_(self.net.param_list, self.n_agents, self.grad_clip)
        self.optimizer.step()
        self.target.soft_update_from(self.net, self.tau)
        return loss.detach()

    def state_dict(self) -> dict[str, object]:
        return {
            "net": self.net.state_dict(),
            "target": self.target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
        }

    def load_state_dict(self, state: dict[str, object]) -> None:
        self.net.load_state_dict(state["net"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
