"""Stacked MLPs: G same-shaped networks evaluated with one batched matmul per layer.

Group g's layer k is `weights[k][g]` (in, out) and `biases[k][g]` (1, out), so group g is the
nn.Linear stack with weights `weights[k][g].T`. A forward pass over inputs (G, B, in) is one
`torch.baddbmm` per layer instead of G separate `nn.Linear` calls. Agents' actors are G = n_agents
groups; their critics G = n_agents, or 2 n_agents with twins.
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
        self._cache_parameters()

    def _cache_parameters(self) -> None:
        # Plain tuples of the Parameter objects: reading a ParameterList or calling parameters()
        # costs microseconds each, dozens of times per update round. (load_state_dict updates
        # parameters in place, deepcopy maps the tuples to the copies, _apply refreshes them.)
        self.layers = tuple(zip(self.weights, self.biases, strict=True))
        self.param_list = (*self.weights, *self.biases)  # the order of parameters()

    def _apply(self, fn, recurse=True):
        module = super()._apply(fn, recurse)
        self._cache_parameters()  # .to() / .cuda() may replace the Parameter objects
        return module

    def forward(self, x: torch.Tensor, groups: slice | None = None) -> torch.Tensor:
        """x (G, B, in) per-group inputs, or (B, in) one input shared by every group -> (G, B, out).

        `groups` evaluates only a slice of the stack (e.g. the first twin of each agent's critics).
        """
        return self.rest(self.first_layer(x, groups), groups)

    # Inside the network activations are feature-major, (G, features, B): every product then has
    # the batch as its long last dimension, which CPU BLAS runs several times faster than a
    # (B, 64) @ (64, 1) product (the critic's last layer) and faster than (B, 64) @ (64, 64) too.
    def first_layer(self, x: torch.Tensor, groups: slice | None = None) -> torch.Tensor:
        """The first affine layer (W_1^T x + b_1, before its ReLU), feature-major (G, h_1, B)."""
        sl = groups if groups is not None else slice(None)
        # Always through a slice, even a full one: autograd.grad then returns the weight gradient
        # contiguous, as the parameter (through the bare transpose it would be strided).
        w, b = self.layers[0][0][sl], self.layers[0][1][sl]
        if x.dim() == 3:
            return torch.baddbmm(b.transpose(1, 2), w.transpose(1, 2), x.transpose(1, 2))
        # Shared input: one (G*h_1, in) @ (in, B) matmul for all groups instead of G copies.
        g, fan_in, fan_out = w.shape
        h = torch.addmm(b.reshape(g * fan_out, 1), w.transpose(1, 2).reshape(-1, fan_in), x.T)
        return h.view(g, fan_out, -1)

    def rest(self, pre: torch.Tensor, groups: slice | None = None) -> torch.Tensor:
        """ReLU and the remaining layers on a feature-major first_layer output -> (G, B, out)."""
        sl = groups if groups is not None else slice(None)
        x = pre
        for w, b in self.layers[1:]:
            w, b = w[sl], b[sl]  # a slice, as in first_layer
            if w.shape[2] == 1:
                # A single output (a critic's Q): a weighted sum over features. As a product its
                # backward would be a rank-1 bmm (inner dimension 1), slow on CPU.
                x = (w * torch.relu(x)).sum(dim=1, keepdim=True) + b
            else:
                x = torch.baddbmm(b.transpose(1, 2), w.transpose(1, 2), torch.relu(x))
        return x.transpose(1, 2)

    @torch.no_grad()
    def soft_update_from(self, source: StackedMLP, tau: float) -> None:
        """Polyak averaging theta' <- (1 - tau) theta' + tau theta, for every group at once."""
        mine = list(self.parameters())
        torch._foreach_lerp_(mine, list(source.parameters()), tau)


def group_grad_norms(params: Sequence[torch.Tensor], groups: int) -> torch.Tensor:
    """Per-group gradient 2-norms (G,) over stacked parameters whose first dimension is the group.

    Equals `torch.nn.utils.clip_grad_norm_`'s total norm of each group's own network: the norm of
    the per-tensor norms.
    """
    norms = [
        torch.linalg.vector_norm(p.grad.reshape(groups, -1), dim=1)
        for p in params
        if p.grad is not None
    ]
    return torch.linalg.vector_norm(torch.stack(norms), dim=0)


@torch.no_grad()
def clip_group_grad_norms_(
    params: Sequence[torch.Tensor], groups: int, max_norm: float
) -> torch.Tensor:
    """Clip each group's gradient to `max_norm` as torch.nn.utils.clip_grad_norm_ would per network.

    Returns the per-group norms before clipping.
    """
    norms = group_grad_norms(params, groups)
    # Same coefficient as clip_grad_norm_: max_norm / (norm + 1e-6), never above 1.
    coef = (max_norm / (norms + 1e-6)).clamp_(max=1.0)
    grads = [p.grad for p in params if p.grad is not None]
    torch._foreach_mul_(grads, [coef.view(groups, *([1] * (g.dim() - 1))) for g in grads])
    return norms
