"""MATD3 (Ackermann et al. 2019), all agents batched; MADDPG (Lowe et al. 2017) as a special case.

Agent i has a deterministic actor mu_i(o_i) (tanh scaled to the action bounds) and centralized
critics Q_ik(o, a) over all observations o = (o_1..o_n) and actions a = (a_1..a_n), k = 1..K
(K = 2 with twin critics, else 1). One gradient step (`update`) on a batch from the replay buffer:

    a'_j  = clip(mu'_j(o'_j) + clip(eps, -c, c), low, high),   eps ~ N(0, target_noise^2)
    y_i   = r_i + gamma * (1 - d) * (1 - z_i) * min_k Q'_ik(o', a')
                                      d: terminal (not truncation); z_i: agent i's row absorbing
    y_i   = r_i + gamma * min_k Q'_ik(o, s~)   on a row stopped in place (`stopped`): a shield
                                      termination, where the environment never stepped; s~ is
                                      its `stop_actions` smoothed as a' is (design §5, what each
                                      method stores)
    L_Q   = sum_i sum_k mean_i (Q_ik(o, a_1..own_i..a_n) - y_i)^2
    every policy_delay critic steps:
    L_mu  = sum_i mean_i -Q_i1(o, a_1..mu_i(o_i)..a_n)        other agents' actions from the batch
    theta' <- (1 - tau) theta' + tau theta                     actors' and critics' targets

MADDPG: K = 1, target_noise = 0, policy_delay = 1. Each agent's networks are one group of a
stacked `StackedMLP` (groups: actors [agent], critics [twin * n + agent]); one Adam updates all
actors, one all critics. Adam is elementwise, so one optimizer over stacked weights takes exactly
the per-agent steps. Gradient norms are clipped per group, i.e. per network (each twin critic is
its own network), as clip_grad_norm_ on each agent's network would. mean_i is the mean over the
batch's rows that enter agent i's losses (all of them, unless the batch says otherwise).

Batch format (numpy arrays or tensors; B transitions, n agents, D obs dim, A action dim):
    obs (B, n, D), actions (B, n, A) the joint action applied, rewards (B, n), next_obs (B, n, D),
    terminal (B,) bool; and, where a shield overrode agents (design §5, "credit"):
    own_actions (B, n, A)  the action in agent i's own slot of its critic's joint input: its
                           proposal where absorbed, else the applied action
    absorbed (B, n) bool   agent i's row ends in an absorbing state (no bootstrap for agent i;
                           the episode itself goes on)
    stopped (B,) bool      the row was stopped in place: no o' of its own, so every agent
                           bootstraps from o itself with the joint action stop_actions
    stop_actions (B, n, A) the joint action with which the backup acts in the unsafe agents'
                           place on a row stopped in place
    learns (B, n) bool     the rows that enter agent i's losses (default: all), each agent's
                           losses being means over its own rows

so that critic i sees (o, a_1..own_i..a_n): the others' actions are always the ones applied.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping

import numpy as np
import torch

from dsmarl.learners.errors import NonFiniteError
from dsmarl.learners.learner_state import LearnerCheckpoint
from dsmarl.learners.networks import StackedMLP, clip_group_grad_norms_
from dsmarl.learners.noise import add_gaussian_noise
from dsmarl.learners.setup import learner_seeds, resolve_device
from dsmarl.spec.learner import LearnerSpec

Batch = Mapping[str, "np.ndarray | torch.Tensor"]


class MATD3(LearnerCheckpoint):
    """Batched MATD3 / MADDPG learner for n agents; see the module docstring for the equations."""

    def __init__(
        self,
        spec: LearnerSpec,
        n_agents: int,
        obs_dim: int,
        action_dim: int = 2,
        action_low: float | np.ndarray = -1.0,
        action_high: float | np.ndarray = 1.0,
        seed: int = 0,
        device: str = "cpu",
    ) -> None:
        self.spec = spec
        self.n_agents, self.obs_dim, self.action_dim = n_agents, obs_dim, action_dim
        self.device = resolve_device(device)
        self.n_twins = 2 if spec.twin_critics else 1
        self.policy_delay = int(spec.policy_delay)
        self.target_noise = float(spec.target_noise)

        self._set_action_bounds(action_low, action_high)

        init_seed, smoothing_seed, self.np_rng = learner_seeds(seed)
        init = torch.Generator().manual_seed(init_seed)
        joint_dim = n_agents * (obs_dim + action_dim)
        hidden = spec.hidden_sizes
        self.actor = StackedMLP(n_agents, obs_dim, hidden, action_dim, generator=init)
        self.critic = StackedMLP(self.n_twins * n_agents, joint_dim, hidden, 1, generator=init)
        self.actor.to(self.device)
        self.critic.to(self.device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_optimizer = torch.optim.Adam(
            self.actor.parameters(), lr=spec.actor_lr, fused=True
        )
        self.critic_optimizer = torch.optim.Adam(
            self.critic.parameters(), lr=spec.critic_lr, fused=True
        )
        self.smoothing_rng = torch.Generator(device=self.device).manual_seed(smoothing_seed)
        # _own_slot[i, 0, j, 0] = 1 where critic i's joint action takes agent i's own policy action
        eye = torch.eye(n_agents, device=self.device)
        self._own_slot = eye.view(n_agents, 1, n_agents, 1)
        self.critic_steps = 0
        self.actor_steps = 0

    def _set_action_bounds(self, action_low, action_high) -> None:
        dim = self.action_dim
        low = np.broadcast_to(np.asarray(action_low, np.float32), (dim,)).copy()
        high = np.broadcast_to(np.asarray(action_high, np.float32), (dim,)).copy()
        if np.any(low >= high):
            raise ValueError(f"action_low {low} must be below action_high {high}")
        self.action_low, self.action_high = low, high
        self._low = torch.as_tensor(low, device=self.device)
        self._high = torch.as_tensor(high, device=self.device)
        # tanh in [-1, 1] -> [low, high]
        self._center = (self._high + self._low) / 2
        self._half = (self._high - self._low) / 2

    # ----------------------------------------------------------------------------- acting
    def _policy(self, net: StackedMLP, obs: torch.Tensor) -> torch.Tensor:
        """obs (n, B, D) -> actions (n, B, A) in [low, high]."""
        return torch.addcmul(self._center, self._half, torch.tanh(net(obs)))

    @torch.no_grad()
    def act(self, observations: np.ndarray, sigma: float = 0.0) -> np.ndarray:
        """observations (B, n, D) -> actions (B, n, A): mu(o) + N(0, sigma^2), clipped to bounds.

        sigma 0 is the greedy policy and draws no noise.
        """
        obs = torch.as_tensor(observations, dtype=torch.float32, device=self.device)
        actions = self._policy(self.actor, obs.transpose(0, 1)).transpose(0, 1)
        return add_gaussian_noise(
            actions.cpu().numpy(), sigma, self.np_rng, self.action_low, self.action_high
        )

    # ----------------------------------------------------------------------------- targets
    def _tensors(self, batch: Batch) -> dict[str, torch.Tensor]:
        # float32 throughout; boolean fields (terminal, absorbed, learns) become 0/1 masks
        return {
            k: torch.as_tensor(v, dtype=torch.float32, device=self.device) for k, v in batch.items()
        }

    @torch.no_grad()
    def target_actions(self, next_obs: torch.Tensor) -> torch.Tensor:
        """a' (B, n, A) = clip(mu'(o') + clip(eps, -c, c), low, high); eps drawn if smoothing."""
        next_actions = self._policy(self.actor_target, next_obs.transpose(0, 1)).transpose(0, 1)
        return self._smoothed(next_actions)

    def _smoothed(self, actions: torch.Tensor) -> torch.Tensor:
        """TD3's target smoothing: clip(a + clip(eps, -c, c), low, high); a itself without it."""
        if self.target_noise <= 0:
            return actions
        eps = torch.randn(actions.shape, generator=self.smoothing_rng, device=self.device)
        clip = self.spec.target_noise_clip
        return (actions + eps.mul_(self.target_noise).clamp_(-clip, clip)).clamp(
            self._low, self._high
        )

    def _target_values(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """min_k Q'_ik(o, a) (n, B): the target critics on a joint observation and action."""
        size = obs.shape[0]
        joint = torch.cat([obs.reshape(size, -1), actions.reshape(size, -1)], dim=1)
        # The joint input is the same for every critic: one shared-input forward for all n*K.
        q = self.critic_target(joint).view(self.n_twins, self.n_agents, size)
        return q.amin(dim=0)  # twin minimum (K = 1: the single critic)

    @torch.no_grad()
    def stopped_values(self, b: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """(n, B) min_k Q'_ik(o, s~) on the rows stopped in place, 0 elsewhere."""
        values = torch.zeros(self.n_agents, b["stopped"].shape[0], device=self.device)
        rows = b["stopped"].nonzero().squeeze(1)
        if rows.numel():
            actions = self._smoothed(b["stop_actions"].index_select(0, rows))
            values[:, rows] = self._target_values(b["obs"].index_select(0, rows), actions)
        return values

    def _not_done(self, b: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """(n, B) bootstrap mask: 1 - terminal, and 0 for an agent whose row is absorbing."""
        not_done = (1.0 - b["terminal"]).unsqueeze(0).expand(self.n_agents, -1)
        if "absorbed" in b:
            not_done = not_done * (1.0 - b["absorbed"].transpose(0, 1))
        return not_done

    @torch.no_grad()
    def critic_targets(self, batch: Batch) -> torch.Tensor:
        """y (n, B) as the module docstring says; advances the smoothing RNG."""
        b = self._tensors(batch)  # a no-op on tensors already converted by update
        q_next = self._target_values(b["next_obs"], self.target_actions(b["next_obs"]))
        rewards = b["rewards"].transpose(0, 1)
        if "stopped" not in b:
            return rewards + self.spec.gamma * self._not_done(b) * q_next
        # a row stopped in place bootstraps from o itself, with the backup acting
        stopped = b["stopped"]
        q_next = (1.0 - stopped) * self._not_done(b) * q_next + stopped * self.stopped_values(b)
        return rewards + self.spec.gamma * q_next

    # ----------------------------------------------------------------------------- update
    def update(self, batch: Batch) -> dict[str, float]:
        """One gradient step of the critics; actors and targets as the policy delay says.

        Returns the losses, averaged over agents (critic: also over twins), as floats.
        Raises NonFiniteError (before stepping) if a loss is NaN or infinite.
        """
        b = self._tensors(batch)
        n = self.n_agents
        losses: dict[str, float] = {}

        x = self._joint_input(b)
        critic_loss = self._critic_losses(b, x).sum()
        losses["critic_loss"] = self._check("critic_loss", critic_loss) / (n * self.n_twins)
        self.critic_optimizer.zero_grad(set_to_none=True)
        critic_loss.backward()
        self._clip("critic", self.critic)
        self.critic_optimizer.step()
        self.critic_steps += 1

        if self.critic_steps % self.policy_delay == 0:
            losses["actor_loss"] = self._actor_step(b, x) / n
            self.actor_target.soft_update_from(self.actor, self.spec.tau)
            self.critic_target.soft_update_from(self.critic, self.spec.tau)
        self._check_parameters()
        return losses

    def critic_losses(self, batch: Batch) -> torch.Tensor:
        """(K, n): each critic's loss on a batch, mean_i (Q_ik(o, a_1..own_i..a_n) - y_i)^2.

        What `update` minimises, without its step; advances the smoothing RNG (critic_targets)."""
        b = self._tensors(batch)
        return self._critic_losses(b, self._joint_input(b))

    def actor_losses(self, batch: Batch) -> torch.Tensor:
        """(n,): each actor's loss on a batch, mean_i -Q_i1(o, a_1..mu_i(o_i)..a_n) (+ penalty).

        What `update`'s actor step minimises, without the step."""
        b = self._tensors(batch)
        return self._actor_losses(b, self._joint_input(b))

    @staticmethod
    def _joint_input(b: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """(B, n (D + A)): the joint observation and the joint action applied."""
        size = b["obs"].shape[0]
        return torch.cat([b["obs"].reshape(size, -1), b["actions"].reshape(size, -1)], dim=1)

    def _critic_losses(self, b: Mapping[str, torch.Tensor], x: torch.Tensor) -> torch.Tensor:
        y = self.critic_targets(b)
        q = self._critic_values(x, b).view(self.n_twins, self.n_agents, x.shape[0])
        return self._agent_mean((q - y).pow(2), b)

    def _own_slot_weights(self, groups: int) -> torch.Tensor:
        """(groups, A, h_1): the first-layer rows of critic g's input slot for its own agent's
        action (agent g mod n), for the first `groups` critics."""
        n, a = self.n_agents, self.action_dim
        w_act = self.critic.weights[0][:groups, n * self.obs_dim :].view(groups, n, a, -1)
        critics = torch.arange(groups, device=self.device)
        return w_act[critics, critics % n]

    def _critic_values(self, x: torch.Tensor, b: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Q (K*n, B, 1) of every critic on its agent's joint input (o, a_1..own_i..a_n)."""
        if "own_actions" not in b:
            # The joint input is the same for every critic: one shared-input forward for all n*K.
            return self.critic(x)
        # The first layer is affine, so critic i's input with agent i's own action in its slot is
        # the shared x plus (own_i - a_i) times that slot's rows (as in _actor_step).
        groups = self.n_twins * self.n_agents
        change = (b["own_actions"] - b["actions"]).transpose(0, 1).repeat(self.n_twins, 1, 1)
        w_own = self._own_slot_weights(groups)
        pre = torch.baddbmm(
            self.critic.first_layer(x), w_own.transpose(1, 2), change.transpose(1, 2)
        )
        return self.critic.rest(pre)

    @staticmethod
    def _agent_mean(values: torch.Tensor, b: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """(..., n, B) -> (..., n): each agent's mean over the rows that enter its losses."""
        if "learns" not in b:
            return values.mean(dim=-1)
        learns = b["learns"].transpose(0, 1)  # (n, B)
        return (values * learns).sum(dim=-1) / learns.sum(dim=-1).clamp(min=1.0)

    def _actor_losses(self, b: Mapping[str, torch.Tensor], x: torch.Tensor) -> torch.Tensor:
        """L_mu_i = mean_i -Q_i1(o, a_1..mu_i(o_i)..a_n) (n,): the other agents' actions are
        the applied ones, in every row."""
        n = self.n_agents
        raw = self.actor(b["obs"].transpose(0, 1))  # (n, B, A), before the tanh
        mu = torch.addcmul(self._center, self._half, torch.tanh(raw))
        # Critic i's first layer is affine in its input, so on (o, a_1..mu_i..a_n) it is its value
        # on the batch's joint input x = (o, a) plus (mu_i - a_i) times the rows of agent i's own
        # action slot. The first part is constant for the actors' gradient (one shared matmul).
        first = self.critic.first_layer(x, groups=slice(0, n))  # (n, h_1, B), first twins
        w_own = self._own_slot_weights(n)  # (n, A, h_1): critic i's rows for agent i's action
        own = b["actions"].transpose(0, 1)  # (n, B, A)
        pre = torch.baddbmm(first, w_own.transpose(1, 2), (mu - own).transpose(1, 2))
        q = self.critic.rest(pre, groups=slice(0, n)).squeeze(-1)  # (n, B)
        losses = -self._agent_mean(q, b)
        if self.spec.actor_preactivation_penalty > 0:
            # openai/maddpg's regulariser: keeps the actors' tanh out of saturation.
            losses = losses + self.spec.actor_preactivation_penalty * self._agent_mean(
                raw.pow(2).mean(dim=2), b
            )
        return losses

    def _actor_step(self, b: Mapping[str, torch.Tensor], x: torch.Tensor) -> float:
        """L_mu = sum_i L_mu_i; gradients to the actors only."""
        actor_loss = self._actor_losses(b, x).sum()
        loss = self._check("actor_loss", actor_loss)
        params = list(self.actor.param_list)
        # autograd.grad w.r.t. the actors only: the critics' weight gradients are never computed.
        grads = torch.autograd.grad(actor_loss, params)
        for p, g in zip(params, grads, strict=True):
            # .backward() gives a gradient the parameter's strides; a direct assignment must too:
            # torch's fused CPU Adam mis-steps a strided gradient (checked on torch 2.13).
            p.grad = g.contiguous()
        self._clip("actor", self.actor)
        self.actor_optimizer.step()
        self.actor_steps += 1
        return loss

    def _clip(self, name: str, net: StackedMLP) -> None:
        """Per-network gradient-norm clip; a non-finite gradient stops before the optimizer step."""
        if self.spec.grad_clip is not None:
            norms = clip_group_grad_norms_(net.param_list, net.groups, self.spec.grad_clip)
            if not bool(torch.isfinite(norms).all()):
                raise NonFiniteError(
                    f"{name} gradient norm is non-finite at critic step {self.critic_steps + 1}: "
                    f"{norms.tolist()}"
                )

    def _check(self, name: str, loss: torch.Tensor) -> float:
        value = float(loss.detach())
        if not np.isfinite(value):
            raise NonFiniteError(
                f"{name} is {value} at critic step {self.critic_steps + 1}; parameters not updated "
                "by this loss (lower the learning rates or check rewards and observations)"
            )
        return value

    def _check_parameters(self) -> None:
        nets = [self.actor, self.critic]
        # one fused norm kernel over all parameters: cheap enough to run after every step
        norms = torch._foreach_norm([p.detach() for net in nets for p in net.param_list])
        if not bool(torch.isfinite(torch.stack(norms)).all()):
            raise NonFiniteError(
                f"a network parameter became non-finite at step {self.critic_steps}"
            )


MADDPG_SETTINGS = {"twin_critics": False, "policy_delay": 1, "target_noise": 0.0}


class MADDPG(MATD3):
    """MADDPG (Lowe et al. 2017): MATD3 with one critic, no target smoothing and no policy delay."""

    def __init__(self, spec: LearnerSpec, *args, **kwargs) -> None:
        different = {
            k: getattr(spec, k) for k, v in MADDPG_SETTINGS.items() if getattr(spec, k) != v
        }
        if different:
            raise ValueError(
                f"MADDPG has one critic, no smoothing and no delay; the spec sets {different}"
            )
        super().__init__(spec, *args, **kwargs)


def learner_class(spec: LearnerSpec) -> type[MATD3]:
    """MADDPG where the spec's settings are MADDPG's, else MATD3 (the general case)."""
    is_maddpg = all(getattr(spec, k) == v for k, v in MADDPG_SETTINGS.items())
    return MADDPG if is_maddpg else MATD3
