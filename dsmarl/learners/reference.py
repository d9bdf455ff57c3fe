"""A plain per-agent MATD3 / MADDPG: one nn.Module and one optimizer per agent, a Python loop.

It exists to check the batched learner (tests: same batch, same initial weights, same parameters
after several updates) and as the baseline of benchmarks/train_throughput.py. It follows the
equations of dsmarl.learners.matd3 the textbook way and shares no code with it but the noise draw's
shape (one (B, n, A) draw from the same generator) so that both see the same smoothing noise.
"""

from __future__ import annotations

import copy
import itertools

import torch
from torch import nn

from dsmarl.learners.matd3 import MATD3, Batch
from dsmarl.learners.networks import StackedMLP


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for k, (a, b) in enumerate(itertools.pairwise(sizes)):
        layers.append(nn.Linear(a, b))
        if k < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def _copy_group(stacked: StackedMLP, group: int, seq: nn.Sequential) -> None:
    linears = [m for m in seq if isinstance(m, nn.Linear)]
    with torch.no_grad():
        for lin, w, b in zip(linears, stacked.weights, stacked.biases, strict=True):
            lin.weight.copy_(w[group].T)
            lin.bias.copy_(b[group, 0])


class Agent(nn.Module):
    """One agent's actor, its K critics over the joint (o, a), and their targets."""

    def __init__(
        self, obs_dim: int, action_dim: int, joint_dim: int, hidden: list[int], twins: int
    ):
        super().__init__()
        self.actor = _mlp([obs_dim, *hidden, action_dim])
        self.critics = nn.ModuleList(_mlp([joint_dim, *hidden, 1]) for _ in range(twins))
        self.actor_target = copy.deepcopy(self.actor)
        self.critics_target = copy.deepcopy(self.critics)


class ReferenceMATD3:
    """Per-agent implementation with the batched learner's weights, optimizers' settings and RNG."""

    def __init__(self, batched: MATD3) -> None:
        spec = batched.spec
        self.spec, self.n = spec, batched.n_agents
        self.twins, self.delay = batched.n_twins, batched.policy_delay
        self.low, self.high = batched._low.cpu(), batched._high.cpu()
        d, a, n = batched.obs_dim, batched.action_dim, batched.n_agents
        hidden = list(spec.hidden_sizes)
        self.agents = [Agent(d, a, n * (d + a), hidden, self.twins) for _ in range(n)]
        for i, agent in enumerate(self.agents):
            _copy_group(batched.actor, i, agent.actor)
            _copy_group(batched.actor_target, i, agent.actor_target)
            for k in range(self.twins):
                _copy_group(batched.critic, k * n + i, agent.critics[k])
                _copy_group(batched.critic_target, k * n + i, agent.critics_target[k])
        self.actor_opts = [
            torch.optim.Adam(ag.actor.parameters(), lr=spec.actor_lr) for ag in self.agents
        ]
        self.critic_opts = [
            torch.optim.Adam(ag.critics.parameters(), lr=spec.critic_lr) for ag in self.agents
        ]
        self.rng = torch.Generator().manual_seed(0)
        self.rng.set_state(batched.smoothing_rng.get_state())
        self.steps = 0

    def policy(self, net: nn.Module, obs: torch.Tensor) -> torch.Tensor:
        return (self.high + self.low) / 2 + (self.high - self.low) / 2 * torch.tanh(net(obs))

    def update(self, batch: Batch) -> None:
        t = {k: torch.as_tensor(v, dtype=torch.float32) for k, v in batch.items()}
        obs, act, rew, next_obs = t["obs"], t["actions"], t["rewards"], t["next_obs"]
        size, spec = obs.shape[0], self.spec
        own = t.get("own_actions", act)
        absorbed = t.get("absorbed", torch.zeros(size, self.n))
        learns = t.get("learns", torch.ones(size, self.n))
        with torch.no_grad():
            next_act = torch.stack(
                [self.policy(ag.actor_target, next_obs[:, j]) for j, ag in enumerate(self.agents)],
                1,
            )
            if spec.target_noise > 0:
                eps = torch.randn(next_act.shape, generator=self.rng) * spec.target_noise
                eps = eps.clamp(-spec.target_noise_clip, spec.target_noise_clip)
                next_act = torch.max(torch.min(next_act + eps, self.high), self.low)
            next_x = torch.cat([next_obs.reshape(size, -1), next_act.reshape(size, -1)], 1)
        for i, agent in enumerate(self.agents):
            # Agent i's joint action: the applied one, with its own slot from own_actions.
            joint = act.clone()
            joint[:, i] = own[:, i]
            x = torch.cat([obs.reshape(size, -1), joint.reshape(size, -1)], 1)
            m = learns[:, i]
            with torch.no_grad():
                q_next = torch.stack([c(next_x).squeeze(1) for c in agent.critics_target]).min(0)[0]
                not_done = (1.0 - t["terminal"]) * (1.0 - absorbed[:, i])
                y = rew[:, i] + spec.gamma * not_done * q_next
            loss = sum(
                (m * (c(x).squeeze(1) - y) ** 2).sum() / m.sum().clamp(min=1.0)
                for c in agent.critics
            )
            self.critic_opts[i].zero_grad()
            loss.backward()
            if spec.grad_clip is not None:
                for c in agent.critics:
                    nn.utils.clip_grad_norm_(c.parameters(), spec.grad_clip)
            self.critic_opts[i].step()
        self.steps += 1
        if self.steps % self.delay:
            return
        for i, agent in enumerate(self.agents):
            joint = act.clone()
            raw = agent.actor(obs[:, i])
            joint[:, i] = (self.high + self.low) / 2 + (self.high - self.low) / 2 * torch.tanh(raw)
            xi = torch.cat([obs.reshape(size, -1), joint.reshape(size, -1)], 1)
            m = learns[:, i]
            loss = -(m * agent.critics[0](xi).squeeze(1)).sum() / m.sum().clamp(min=1.0)
            if spec.actor_preactivation_penalty > 0:
                penalty = (m * raw.pow(2).mean(dim=1)).sum() / m.sum().clamp(min=1.0)
                loss = loss + spec.actor_preactivation_penalty * penalty
            self.actor_opts[i].zero_grad()
            loss.backward()
            if spec.grad_clip is not None:
                nn.utils.clip_grad_norm_(agent.actor.parameters(), spec.grad_clip)
            self.actor_opts[i].step()
        with torch.no_grad():
            for agent in self.agents:
                for net, target in [
                    (agent.actor, agent.actor_target),
                    (agent.critics, agent.critics_target),
                ]:
                    for p, pt in zip(net.parameters(), target.parameters(), strict=True):
                        pt.mul_(1 - spec.tau).add_(spec.tau * p)
