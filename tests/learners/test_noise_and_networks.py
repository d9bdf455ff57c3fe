"""Exploration schedule, and stacked networks against per-group nn.Linear / clip_grad_norm_."""

from __future__ import annotations

import numpy as np
import torch
from learner_batches import one_thread  # noqa: F401  (autouse fixture)
from torch import nn

from dsmarl.learners import (
    StackedMLP,
    add_gaussian_noise,
    clip_group_grad_norms_,
    exploration_sigma,
)
from dsmarl.spec.learner import NoiseSpec


def test_sigma_decays_linearly_then_stays():
    noise = NoiseSpec(sigma_start=0.3, sigma_end=0.05, decay_episodes=100)
    assert exploration_sigma(noise, 0) == 0.3
    assert np.isclose(exploration_sigma(noise, 50), 0.175)
    assert np.isclose(exploration_sigma(noise, 100), 0.05)
    assert np.isclose(exploration_sigma(noise, 10_000), 0.05)


def test_gaussian_noise_is_clipped_and_seeded():
    actions = np.zeros((1000, 3, 2), dtype=np.float32)
    low, high = np.array([-1.0, -0.5], np.float32), np.array([1.0, 0.5], np.float32)
    a = add_gaussian_noise(actions, 2.0, np.random.default_rng(0), low, high)
    b = add_gaussian_noise(actions, 2.0, np.random.default_rng(0), low, high)
    assert np.array_equal(a, b) and a.dtype == np.float32
    assert a[..., 1].min() == -0.5 and a[..., 1].max() == 0.5
    small = add_gaussian_noise(actions, 0.1, np.random.default_rng(0), low, high)
    assert 0.09 < small[..., 0].std() < 0.11


def _linear_stack(net: StackedMLP, group: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for k, (w, b) in enumerate(zip(net.weights, net.biases, strict=True)):
        lin = nn.Linear(w.shape[1], w.shape[2])
        with torch.no_grad():
            lin.weight.copy_(w[group].T)
            lin.bias.copy_(b[group, 0])
        layers += [lin] if k == len(net.weights) - 1 else [lin, nn.ReLU()]
    return nn.Sequential(*layers)


def test_stacked_forward_and_clipping_equal_per_group_networks():
    torch.manual_seed(0)
    net = StackedMLP(4, 6, (8, 8), 3, generator=torch.Generator().manual_seed(1))
    singles = [_linear_stack(net, g) for g in range(4)]
    x = torch.randn(4, 10, 6)
    shared = torch.randn(10, 6)
    out, out_shared = net(x), net(shared)
    for g, single in enumerate(singles):
        assert torch.allclose(out[g], single(x[g]), atol=1e-6)
        assert torch.allclose(out_shared[g], single(shared), atol=1e-6)
    assert torch.allclose(net(x[1:3], groups=slice(1, 3)), out[1:3])
    # per-group gradient clipping equals clip_grad_norm_ on each group's own network
    weights = torch.arange(1.0, 5.0)  # different losses per group: different norms
    (out.sum(dim=(1, 2)) * weights).sum().backward()
    for g, single in enumerate(singles):
        (single(x[g]).sum() * weights[g]).backward()
    norms = clip_group_grad_norms_(list(net.parameters()), 4, max_norm=45.0)
    for g, single in enumerate(singles):
        total = nn.utils.clip_grad_norm_(single.parameters(), 45.0)
        assert torch.allclose(norms[g], total, rtol=1e-5)
        linears = [m for m in single if isinstance(m, nn.Linear)]
        for lin, w, b in zip(linears, net.weights, net.biases, strict=True):
            assert torch.allclose(w.grad[g], lin.weight.grad.T, rtol=1e-5, atol=1e-6)
            assert torch.allclose(b.grad[g, 0], lin.bias.grad, rtol=1e-5, atol=1e-6)
    assert (norms > 45.0).any() and (norms < 45.0).any()  # both branches of the clip exercised


def test_soft_update_is_polyak():
    src = StackedMLP(2, 3, (4,), 1, generator=torch.Generator().manual_seed(0))
    dst = StackedMLP(2, 3, (4,), 1, generator=torch.Generator().manual_seed(1))
    before = [p.detach().clone() for p in dst.parameters()]
    dst.soft_update_from(src, 0.25)
    for old, new, s in zip(before, dst.parameters(), src.parameters(), strict=True):
        assert torch.allclose(new, 0.75 * old + 0.25 * s)
