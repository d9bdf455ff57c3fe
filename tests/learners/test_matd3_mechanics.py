"""MATD3's pieces one by one: smoothing, delay, twin minimum, bootstrapping, state, errors."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch
from learner_batches import make_batch, one_thread  # noqa: F401  (autouse fixture)

from dsmarl.learners import MATD3, DeviceError, NonFiniteError
from dsmarl.spec.learner import LearnerSpec


def _learner(algorithm: str = "matd3", seed: int = 0, **spec) -> MATD3:
    spec.setdefault("hidden_sizes", (16, 16))
    return MATD3(LearnerSpec(algorithm=algorithm, **spec), n_agents=3, obs_dim=5, seed=seed)


def _params(net: torch.nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in net.parameters()]


def _same(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


def test_algorithm_defaults_resolve():
    assert _learner("maddpg").n_twins == 1 and _learner("maddpg").policy_delay == 1
    m = _learner("matd3")
    assert (m.n_twins, m.policy_delay, m.target_noise) == (2, 2, 0.2)


def test_target_smoothing_noise_is_clipped_and_actions_stay_in_bounds():
    learner = _learner(target_noise=1e6, target_noise_clip=0.3)
    next_obs = 30 * torch.randn(512, 3, 5)  # large: many greedy actions near the bounds
    with torch.no_grad():
        greedy = learner._policy(learner.actor_target, next_obs.transpose(0, 1)).transpose(0, 1)
    smoothed = learner.target_actions(next_obs)
    assert bool((smoothed >= -1).all() and (smoothed <= 1).all())
    offset = smoothed - greedy
    assert offset.abs().max().item() <= 0.3 + 1e-6
    # sigma 1e6 >> clip: every component not cut by a bound is moved by exactly +-clip
    inside = (smoothed > -1) & (smoothed < 1)
    assert torch.allclose(offset[inside].abs(), torch.tensor(0.3), atol=1e-6)
    assert bool((~inside).any())  # some were clipped to the bounds


def test_maddpg_draws_no_smoothing_noise():
    learner = _learner("maddpg")
    state = learner.smoothing_rng.get_state()
    next_obs = torch.randn(8, 3, 5)
    with torch.no_grad():
        greedy = learner._policy(learner.actor_target, next_obs.transpose(0, 1)).transpose(0, 1)
    assert torch.equal(learner.target_actions(next_obs), greedy)
    assert torch.equal(learner.smoothing_rng.get_state(), state)


def test_policy_delay_leaves_actor_and_targets_alone_between_actor_steps():
    learner = _learner("matd3", policy_delay=3)
    rng = np.random.default_rng(0)
    for step in range(1, 7):
        actor, critic, targets = (
            _params(learner.actor),
            _params(learner.critic),
            _params(learner.actor_target) + _params(learner.critic_target),
        )
        losses = learner.update(make_batch(rng))
        assert not _same(critic, _params(learner.critic))  # critics learn every step
        actor_step = step % 3 == 0
        assert ("actor_loss" in losses) == actor_step
        assert _same(actor, _params(learner.actor)) != actor_step
        new_targets = _params(learner.actor_target) + _params(learner.critic_target)
        assert _same(targets, new_targets) != actor_step
    assert (learner.critic_steps, learner.actor_steps) == (6, 2)


def test_target_uses_the_minimum_of_the_twin_critics():
    learner = _learner("matd3", target_noise=0.0)
    batch = make_batch(np.random.default_rng(1))
    batch["terminal"][:] = False
    last_bias = learner.critic_target.biases[-1]  # (2n, 1, 1): twin k of agent i at k * n + i
    with torch.no_grad():
        last_bias[3:] += 100.0  # twin 2 far above twin 1: the target follows twin 1
    y_low = learner.critic_targets(batch)
    with torch.no_grad():
        last_bias[3:] -= 200.0  # twin 2 far below: the target follows twin 2
    y_high_removed = learner.critic_targets(batch)
    # y = r + gamma * min(Q1, Q2): moving twin 2 from +100 to -100 moves y by gamma * (Q2 - Q1)
    with torch.no_grad():
        size = batch["obs"].shape[0]
        a_next = learner.target_actions(torch.as_tensor(batch["next_obs"]))
        x = torch.cat(
            [torch.as_tensor(batch["next_obs"]).reshape(size, -1), a_next.reshape(size, -1)], 1
        )
        q = learner.critic_target(x).view(2, 3, size)
    r = torch.as_tensor(batch["rewards"]).T
    assert torch.allclose(y_low, r + 0.95 * q[0], atol=1e-5)
    assert torch.allclose(y_high_removed, r + 0.95 * q[1], atol=1e-5)
    assert bool((q[1] < q[0]).all())


def test_terminal_does_not_bootstrap_but_truncation_does():
    learner = _learner("maddpg", gamma=0.9)
    batch = make_batch(np.random.default_rng(2), size=4)
    batch["terminal"] = np.array([True, False, True, False])  # False: a time-limit truncation
    y = learner.critic_targets(batch)
    r = torch.as_tensor(batch["rewards"]).T
    with torch.no_grad():
        next_obs = torch.as_tensor(batch["next_obs"])
        x = torch.cat([next_obs.reshape(4, -1), learner.target_actions(next_obs).reshape(4, -1)], 1)
        q_next = learner.critic_target(x).view(3, 4)
    assert torch.equal(y[:, [0, 2]], r[:, [0, 2]])
    assert torch.allclose(y[:, [1, 3]], r[:, [1, 3]] + 0.9 * q_next[:, [1, 3]], atol=1e-6)
    # A per-agent absorbing row: agent 1 of transition 1 does not bootstrap, the others do
    batch["absorbed"] = np.zeros((4, 3), dtype=bool)
    batch["absorbed"][1, 1] = True
    y2 = learner.critic_targets(batch)
    assert y2[1, 1] == r[1, 1]
    assert torch.allclose(y2[0, 1], y[0, 1]) and torch.allclose(y2[2, 1], y[2, 1])


def test_same_seed_same_parameters_and_resume_is_exact():
    rng = np.random.default_rng(5)
    batches = [make_batch(rng) for _ in range(6)]
    a, b = _learner(seed=7), _learner(seed=7)
    assert _same(_params(a.critic), _params(b.critic))
    assert not _same(_params(a.critic), _params(_learner(seed=8).critic))
    for batch in batches[:3]:
        a.update(batch)
        b.update(batch)
    buffer = io.BytesIO()
    torch.save(b.state_dict(), buffer)  # checkpoint b mid-way, restore into a fresh learner
    buffer.seek(0)
    c = _learner(seed=123)
    c.load_state_dict(torch.load(buffer, weights_only=False))
    obs = np.random.default_rng(0).standard_normal((4, 3, 5)).astype(np.float32)
    for batch in batches[3:]:
        a.update(batch)
        c.update(batch)
    for net in ["actor", "critic", "actor_target", "critic_target"]:
        assert _same(_params(getattr(a, net)), _params(getattr(c, net))), net
    assert np.array_equal(a.act(obs, sigma=0.3), c.act(obs, sigma=0.3))  # exploration RNG too


def test_act_shapes_bounds_and_greedy():
    learner = MATD3(
        LearnerSpec(hidden_sizes=(8,)), 3, 5, action_low=[-2.0, 0.0], action_high=[2.0, 0.5]
    )
    obs = np.random.default_rng(0).standard_normal((10, 3, 5)).astype(np.float32) * 50
    state = learner.np_rng.bit_generator.state
    greedy = learner.act(obs, sigma=0.0)
    assert learner.np_rng.bit_generator.state == state  # greedy draws nothing
    assert greedy.shape == (10, 3, 2) and greedy.dtype == np.float32
    assert np.array_equal(greedy, learner.act(obs, sigma=0.0))
    noisy = learner.act(obs, sigma=5.0)
    for a in (greedy, noisy):
        assert (a[..., 0] >= -2).all() and (a[..., 0] <= 2).all()
        assert (a[..., 1] >= 0).all() and (a[..., 1] <= 0.5).all()
    assert not np.array_equal(noisy, greedy)


def test_non_finite_loss_raises_before_the_step():
    learner = _learner("maddpg")
    batch = make_batch(np.random.default_rng(0))
    batch["rewards"][0, 0] = np.nan
    before = _params(learner.critic)
    with pytest.raises(NonFiniteError, match="critic_loss"):
        learner.update(batch)
    assert _same(before, _params(learner.critic))


def test_non_finite_parameter_raises():
    learner = _learner("maddpg")
    with torch.no_grad():
        learner.actor.weights[0][1, 0, 0] = float("inf")
    with pytest.raises(NonFiniteError):
        learner.update(make_batch(np.random.default_rng(0)))


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the error on a machine without CUDA")
def test_cuda_without_a_device_is_a_clear_error():
    with pytest.raises(DeviceError, match="--device cuda: torch sees no CUDA device"):
        MATD3(LearnerSpec(hidden_sizes=(16, 16)), n_agents=3, obs_dim=5, seed=0, device="cuda")
    with pytest.raises(DeviceError, match="expected cpu, cuda or cuda:N"):
        MATD3(LearnerSpec(hidden_sizes=(16, 16)), n_agents=3, obs_dim=5, seed=0, device="tpu")


def test_a_spec_naming_a_device_is_read_with_a_notice_and_names_no_experiment():
    from dsmarl.spec.learner import SpecDeprecationWarning

    with pytest.warns(SpecDeprecationWarning, match="learner.device"):
        named = LearnerSpec(device="cuda")
    assert named.device == "cuda" and LearnerSpec().device is None
