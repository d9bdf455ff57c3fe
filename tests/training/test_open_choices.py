"""The choices the paper leaves open (design §12), each on hand-built cases: what is stored,
which thresholds the final shield uses, the noise schedule's unit, SAILR's backup latch, and the
shield's precision. Their defaults are today's behaviour (tests/golden pins that)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dsmarl.learners import exploration_sigma
from dsmarl.shield import conservative_thresholds
from dsmarl.spec.learner import NoiseSpec
from dsmarl.training.greedy_evaluation import evaluate
from dsmarl.training.methods import SailrMethod, build_method
from dsmarl.training.trainer import Trainer

ALWAYS_UNSAFE = [
    {"name": "col", "metric": "obstacle_clearance", "threshold": {"initial": 100.0}},
    {"name": "cross", "metric": "agent_clearance", "threshold": {"initial": 100.0}},
]
INTERVENE = [{"mode": "intervene", "episodes": 40, "band": {"lower": 0.1, "upper": 0.2}}]


def test_intervene_stores_both_keeps_what_happened_and_adds_the_penalised_proposal(
    tiny_spec, change
):
    spec = change(
        tiny_spec, shield={"categories": ALWAYS_UNSAFE, "intervene_stores": "both"},
        schedule=INTERVENE,
    )  # fmt: skip
    expected = Trainer(spec)
    before = expected.observations.copy()
    proposed = expected.learner.act(before, 0.3)  # the noise stream is replayed below
    trainer = Trainer(spec)
    trainer.step()
    b = spec.env.num_envs
    assert len(trainer.buffer) == 2 * b  # every environment had an override
    data = trainer.buffer.data
    applied, proposal = ({k: v[s] for k, v in data.items()} for s in (slice(0, b), slice(b, 2 * b)))
    # What happened: the backup's actions, the real rewards, nobody absorbed, everyone learns.
    backup = trainer.method.shield.backup(before)
    np.testing.assert_allclose(applied["actions"], backup, atol=1e-6)
    np.testing.assert_array_equal(applied["own_actions"], applied["actions"])
    assert not applied["absorbed"].any() and applied["learns"].all()
    assert (applied["rewards"] > -spec.env.reward.crash).any()
    # The counterfactual: the same states and applied actions, each agent's own slot its
    # proposal, absorbing with the crash penalty, for the overridden agents' losses only.
    np.testing.assert_array_equal(proposal["obs"], applied["obs"])
    np.testing.assert_array_equal(proposal["actions"], applied["actions"])
    np.testing.assert_allclose(proposal["own_actions"], proposed, atol=1e-6)
    assert proposal["absorbed"].all() and proposal["learns"].all()
    np.testing.assert_allclose(proposal["rewards"], -spec.env.reward.crash)
    np.testing.assert_array_equal(proposal["next_obs"], applied["next_obs"])


def test_intervene_stores_both_adds_nothing_where_nobody_was_overridden(tiny_spec, change):
    never = [{**c, "threshold": {"initial": 0.0}} for c in ALWAYS_UNSAFE]
    spec = change(
        tiny_spec, shield={"categories": never, "intervene_stores": "both"}, schedule=INTERVENE
    )
    trainer = Trainer(spec)
    trainer.step()
    assert len(trainer.buffer) == spec.env.num_envs
    assert not trainer.buffer.data["absorbed"][: spec.env.num_envs].any()


def test_conservative_thresholds_take_each_categorys_largest_over_the_last_k_windows():
    history = [np.array([0.10, 0.25]), np.array([0.15, 0.20]), np.array([0.10, 0.30]),
               np.array([0.10, 0.25])]  # fmt: skip
    np.testing.assert_allclose(conservative_thresholds(history, 1), [0.10, 0.25])
    np.testing.assert_allclose(conservative_thresholds(history, 3), [0.15, 0.30])
    np.testing.assert_allclose(conservative_thresholds(history, 10), [0.15, 0.30])
    with pytest.raises(ValueError):
        conservative_thresholds(history, 0)


def test_the_final_shield_uses_the_chosen_thresholds(tiny_spec, change):
    spec = change(
        tiny_spec, evaluation={"final_thresholds": "conservative", "conservative_windows": 3}
    )
    trainer = Trainer(spec)
    while not trainer.finished:
        trainer.step()
    after_each_window = np.array([u.thresholds for u in trainer.controller.updates])
    np.testing.assert_allclose(trainer.final_thresholds(), after_each_window[-3:].max(axis=0))
    last = Trainer(tiny_spec)
    while not last.finished:
        last.step()
    np.testing.assert_array_equal(last.final_thresholds(), last.thresholds)


def test_noise_decays_per_episode_or_per_transition():
    per_episode = NoiseSpec(sigma_start=0.3, sigma_end=0.1, decay_episodes=100)
    assert exploration_sigma(per_episode, 50, transitions_done=10**9) == pytest.approx(0.2)
    per_transition = NoiseSpec(
        sigma_start=0.3, sigma_end=0.1, decay_unit="transitions", decay_transitions=1000
    )
    assert exploration_sigma(per_transition, 10**6, transitions_done=250) == pytest.approx(0.25)
    assert exploration_sigma(per_transition, 0, transitions_done=5000) == pytest.approx(0.1)


class ScriptedCostCritic:
    """Cost values that make SAILR intervene on agent 0 of environment 0 at the first call only:
    the decisions are fixed so that the latch's behaviour can be checked step by step."""

    def __init__(self) -> None:
        self.calls = 0

    def evaluate(self, observations, actions):
        self.calls += 1
        values = np.zeros(observations.shape[:2])
        if self.calls == 1:  # the proposal's value (the backup's is the second call)
            values[0, 0] = 1.0
        return values


@pytest.mark.parametrize("latch", [False, True])
def test_sailr_backup_until_episode_end(tiny_spec, change, latch):
    spec = change(
        tiny_spec, shield={"kind": "sailr", "sailr": {"eta": 0.5, "backup_until_episode_end": latch}},
        schedule=[{"mode": "intervene", "episodes": 40}],
    )  # fmt: skip
    method = build_method(spec)
    assert isinstance(method, SailrMethod)
    method.cost_critic = ScriptedCostCritic()
    b, n = spec.env.num_envs, 3
    obs = np.zeros((b, n, 15))
    proposed = np.full((b, n, 2), 0.5)
    first = method.filter(obs, proposed, "intervene", np.zeros(2))
    assert first.overridden[0, 0] and first.overridden.sum() == 1
    assert first.absorbed[0, 0]
    second = method.filter(obs, proposed, "intervene", np.zeros(2))
    # With the latch the backup keeps the agent, but its learner was absorbed only once.
    assert second.overridden[0, 0] == latch and second.overridden.sum() == int(latch)
    assert not second.absorbed.any()
    done = np.zeros(b, dtype=bool)
    done[0] = True
    method.observe_done(done)
    third = method.filter(obs, proposed, "intervene", np.zeros(2))
    assert not third.overridden.any()  # the episode ended: control is back with the learner


def test_sailr_latch_is_in_the_checkpoint(tiny_spec, change):
    spec = change(
        tiny_spec, shield={"kind": "sailr", "sailr": {"eta": 0.0, "backup_until_episode_end": True}},
        schedule=[{"mode": "intervene", "episodes": 40}],
    )  # fmt: skip
    trainer = Trainer(spec)
    for _ in range(5):
        trainer.step()
    trainer.method.learn(trainer.buffer.sample(16, np.random.default_rng(0)))  # off its init
    state = trainer.state_dict()
    assert state["method"] is not None
    again = Trainer(spec)
    again.load_state_dict(state)
    np.testing.assert_array_equal(again.method.latched, trainer.method.latched)
    # The cost critic is the method's, and comes back with it.
    weights = [p.detach() for p in trainer.method.cost_critic.net.parameters()]
    restored = [p.detach() for p in again.method.cost_critic.net.parameters()]
    assert all(torch.equal(a, b) for a, b in zip(weights, restored, strict=True))


def test_shield_precision_leaves_the_evaluation_unchanged(tiny_spec, change):
    spec = change(tiny_spec, shield={"categories": ALWAYS_UNSAFE}, schedule=INTERVENE)
    trainer = Trainer(spec)
    th = trainer.thresholds
    plain = evaluate(trainer.learner, spec.env, trainer.method, th, 20, seed=3)
    counted = evaluate(
        trainer.learner, spec.env, trainer.method, th, 20, seed=3,
        precision_steps=3, categories=spec.shield.categories,
    )  # fmt: skip
    precision = counted.pop("shield_precision")
    assert counted == plain
    assert precision["steps"] == 3
    for name in ("col", "cross"):
        judged, crashed = precision[name]["judged_unsafe"], precision[name]["would_crash"]
        # At threshold 100 every active agent-step is judged unsafe in both categories.
        assert judged == round(plain["mean_length"] * 20 * 3)
        assert 0 <= crashed <= judged
        assert precision[name]["precision"] == pytest.approx(crashed / judged)
