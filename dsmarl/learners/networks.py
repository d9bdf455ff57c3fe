"""Stacked MLPs: G same-shaped networks evaluated with one batched matmul per layer.

Group g's layer k is `weights[k][g]` (in, out) and `biases[k][g]` (1, out); a forward pass over
inputs (G, B, in) is one `torch.baddbmm` per layer instead of G separate `nn.Linear` calls. Agents'
actors are G = n_agents groups; their critics G = n_agents (or 2 n_agents with twins).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch
from torch import nn


class StackedMLP(nn.Module):
    """G same-shaped MLPs (ReLU hidden layers) held as stacked weights (G, in, out)."""

    def __init__(
        self,
        groups: int,
        in_dim: int,
        hidden_sizes: Sequence[int],
        out_dim: int,
        *,
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        self.groups = groups
        sizes = [in_dim, *hidden_sizes, out_dim]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in itertools.pairwise(sizes):
            # nn.Linear's default init (kaiming_uniform with a=sqrt(5) reduces to this bound), so a
            # stacked network starts from the same distribution as a per-agent nn.Linear stack.
            bound = 1.0 / math.sqrt(fan_in)
            w = torch.empty(groups, fan_in, fan_out).uniform_(-bound, bound, generator=generator)
            b = torch.empty(groups, 1, fan_out).uniform_(-bound, bound, generator=generator)
            self.weights.append(nn.Parameter(w))
            self.biases.append(nn.Parameter(b))

    def forward(self, x: torch.Tensor, groups: slice | None = None) -> torch.Tensor:
        """x (G, B, in) per-group inputs, or (B, in) one input shared by every group -> (G, B, out).

        `groups` evaluates only a slice of the stack (e.g. the first twin of each agent's critics).
        """
        sl = groups if groups is not None else slice(None)
        last = len(self.weights) - 1
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            w, b = w[sl], b[sl]
            if x.dim() == 2:
                # Shared input: one (B, in) @ (in, G*out) matmul against all groups side by side
                # is cheaper than broadcasting the input G times into a bmm.
                g, fan_in, fan_out = w.shape
                h = torch.addmm(b.reshape(1, g * fan_out), x, w.transpose(0, 1).reshape(fan_in, -1))
                x = h.view(-1, g, fan_out).transpose(0, 1)
            else:
                x = torch.baddbmm(b, x, w)
            if k < last:
                x = torch.relu(x)
        return x

    @torch.no_grad()
    def soft_update_from(self, source: StackedMLP, tau: float) -> None:
        """Polyak averaging theta' <- (1 - tau) theta' + tau theta, for every group at once."""
        mine = list(self.parameters())
        torch._foreach_lerp_(mine, list(source.parameters()), tau)


def group_grad_norms(params: Sequence[torch.Tensor], groups: int) -> torch.Tensor:
    """Per-group gradient 2-norms (G,) over stacked parameters whose first dimension is the group.

    Equals `torch.nn.utils.clip_grad_norm_`'s total norm of each group's own network.
    """
    squares = [p.grad.reshape(groups, -1).pow(2).sum(dim=1) for p in params if p.grad is not None]
    return torch.stack(squares).sum(dim=0).sqrt()


@torch.no_grad()
def clip_group_grad_norms_(
    params: Sequence[torch.Tensor], groups: int, max_norm: float
) -> torch.Tensor:
    """Clip each group's gradient to `max_norm` as torch.nn.utils.clip_grad_norm_ would per network.

    Returns the per-group norms before clipping.
    """
    norms = group_grad_norms(params, groups)
    # Same coefficient as clip_grad_norm_: max_norm / (norm + 1e-6), never above 1.
    coef = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for p in params:
        if p.grad is not None:
            p.grad.mul_(coef.view(groups, *([1] * (p.dim() - 1))))
    return norms
