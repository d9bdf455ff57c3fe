"""DynamicShield: terminate ends exactly the unsafe environments, intervene overrides exactly the
unsafe agents, none passes through; SAILR's rule."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dsmarl.shield import DynamicShield, ShieldContext, sailr_actions, sailr_intervene
from dsmarl.shield.backup import repulsive_action
from dsmarl.shield.metrics import agent_clearance, displacement, obstacle_clearance
from dsmarl.spec import BackupSpec, EnvSpec, ShieldSpec, register_metric

ENV = EnvSpec()
SHIELD = DynamicShield.from_spec(ShieldSpec(), ENV)
LAYOUT = SHIELD.context.layout
MODEL = {"dt": 0.1, "damping": 0.25, "sensitivity": 3.0, "mass": 1.0, "max_speed": 1.0}


def observations(rng: np.random.Generator, batch: int) -> np.ndarray:
    obs = np.empty((batch, 3, LAYOUT.obs_dim))
    obs[..., LAYOUT.target] = rng.uniform(-6, 6, (batch, 3, 2))
    obs[..., LAYOUT.others] = rng.uniform(-1.5, 1.5, (batch, 3, 4))
    obs[..., LAYOUT.rays] = rng.uniform(0.1, 1.5, (batch, 3, 7))
    obs[..., LAYOUT.velocity] = rng.uniform(-0.7, 0.7, (batch, 3, 2))
    return obs


def reference_unsafe(obs: np.ndarray, actions: np.ndarray, th: np.ndarray) -> np.ndarray:
    """(B, n, 2) from the scalar public functions, independently of the vectorized path."""
    out = np.zeros((*obs.shape[:2], 2), dtype=bool)
    for b in range(obs.shape[0]):
        for i in range(obs.shape[1]):
            o = obs[b, i]
            move = displacement(o[LAYOUT.velocity], np.clip(actions[b, i], -1, 1), **MODEL)
            out[b, i, 0] = obstacle_clearance(o[LAYOUT.rays], LAYOUT.ray_directions, move) <= th[0]
            out[b, i, 1] = agent_clearance(o[LAYOUT.others].reshape(-1, 2), move) <= th[1]
    return out


def reference_backup(o: np.ndarray) -> np.ndarray:
    return repulsive_action(
        o[LAYOUT.rays], LAYOUT.ray_directions, o[LAYOUT.others].reshape(-1, 2),
        d_col=0.9, d_cross=0.6, gain=1.0, action_low=-1.0, action_high=1.0,
    )  # fmt: skip


def test_from_spec() -> None:
    assert SHIELD.names == ("col", "cross")
    assert SHIELD.events == ("col", "cross")
    assert SHIELD.context == ShieldContext.from_env_spec(ENV)


def test_hand_built_terminate_and_intervene() -> None:
    # Two environments. In env 0, agent 1 has an obstacle 0.3 ahead on ray 0 and moves toward
    # it: I_col = 0.3 - 0.03 <= 0.5. Everything else is far. Env 1 is all far.
    obs = np.zeros((2, 3, LAYOUT.obs_dim))
    obs[..., LAYOUT.rays] = 1.5
    obs[..., LAYOUT.others] = [3.0, 0.0, 0.0, 3.0]  # other agents 3 away
    obs[0, 1, LAYOUT.rays.start] = 0.3
    actions = np.zeros((2, 3, 2))
    actions[0, 1] = [1.0, 0.0]
    th = np.array([0.5, 0.5])
    decision = SHIELD.apply(obs, actions, th, "terminate", with_values=True)
    assert SHIELD.apply(obs, actions, th, "terminate").values is None  # only when asked for
    np.testing.assert_array_equal(decision.terminate, [True, False])
    assert decision.unsafe.sum() == 1 and decision.unsafe[0, 1, 0]
    assert not decision.overridden.any()
    np.testing.assert_array_equal(decision.actions, actions)
    np.testing.assert_allclose(decision.values[0, 1], [0.27, 2.97])

    decision = SHIELD.apply(obs, actions, th, "intervene", with_values=True)
    assert not decision.terminate.any()
    np.testing.assert_array_equal(decision.overridden, [[False, True, False], [False] * 3])
    np.testing.assert_allclose(decision.actions[0, 1], [-1.0, 0.0])  # pushed back, clipped
    np.testing.assert_array_equal(decision.actions[1], actions[1])
    np.testing.assert_array_equal(decision.actions[0, [0, 2]], actions[0, [0, 2]])

    # At th = I_col exactly the action is unsafe (I_m <= th_m); just below it is safe.
    i_col = decision.values[0, 1, 0]
    assert SHIELD.apply(obs, actions, np.array([i_col, 0.5]), "terminate").terminate[0]
    assert not SHIELD.apply(obs, actions, np.array([i_col - 1e-9, 0.5]), "terminate").terminate[0]


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(-0.2, 1.2), st.floats(-0.2, 1.2))
def test_terminate_ends_exactly_the_unsafe_environments(seed, th_col, th_cross) -> None:
    rng = np.random.default_rng(seed)
    obs, actions = observations(rng, 24), rng.uniform(-1.2, 1.2, (24, 3, 2))
    th = np.array([th_col, th_cross])
    decision = SHIELD.apply(obs, actions, th, "terminate")
    unsafe = reference_unsafe(obs, actions, th)
    np.testing.assert_array_equal(decision.unsafe, unsafe)
    np.testing.assert_array_equal(decision.terminate, unsafe.any(axis=(1, 2)))
    assert not decision.overridden.any()
    np.testing.assert_array_equal(decision.actions, actions)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(-0.2, 1.2), st.floats(-0.2, 1.2))
def test_intervene_overrides_exactly_the_unsafe_agents(seed, th_col, th_cross) -> None:
    rng = np.random.default_rng(seed)
    obs, actions = observations(rng, 24), rng.uniform(-1, 1, (24, 3, 2))
    th = np.array([th_col, th_cross])
    decision = SHIELD.apply(obs, actions, th, "intervene")
    unsafe = reference_unsafe(obs, actions, th)
    np.testing.assert_array_equal(decision.unsafe, unsafe)
    np.testing.assert_array_equal(decision.overridden, unsafe.any(axis=2))
    assert not decision.terminate.any()
    for b in range(24):
        for i in range(3):
            expected = reference_backup(obs[b, i]) if unsafe[b, i].any() else actions[b, i]
            np.testing.assert_array_equal(decision.actions[b, i], expected)


def test_intervene_with_nothing_unsafe_skips_the_backup() -> None:
    rng = np.random.default_rng(3)
    obs, actions = observations(rng, 8), rng.uniform(-1, 1, (8, 3, 2))
    decision = SHIELD.apply(obs, actions, np.array([-10.0, -10.0]), "intervene")
    assert not decision.overridden.any()
    np.testing.assert_array_equal(decision.actions, actions)


def test_none_mode_passes_through() -> None:
    rng = np.random.default_rng(4)
    obs, actions = observations(rng, 8), rng.uniform(-1, 1, (8, 3, 2))
    decision = SHIELD.apply(obs, actions, np.array([10.0, 10.0]), "none")
    np.testing.assert_array_equal(decision.actions, actions)
    assert decision.unsafe.shape == (8, 3, 2) and not decision.unsafe.any()
    assert not decision.terminate.any() and not decision.overridden.any()
    assert decision.values is None


def test_bad_mode_and_thresholds() -> None:
    obs, actions = np.zeros((1, 3, LAYOUT.obs_dim)), np.zeros((1, 3, 2))
    with pytest.raises(ValueError):
        SHIELD.apply(obs, actions, np.array([0.1, 0.1]), "shield")
    with pytest.raises(ValueError):
        SHIELD.apply(obs, actions, np.array([0.1]), "terminate")


def test_user_registered_metric_and_custom_backup() -> None:
    @register_metric("test_target_distance", replace=True)
    def target_distance(observations, actions, context):
        return np.linalg.norm(observations[..., context.layout.target], axis=-1)

    spec = ShieldSpec(
        categories=[
            {"name": "near", "metric": "test_target_distance", "event": "col",
             "threshold": {"initial": 1.0}},
        ],
        backup=BackupSpec(d_col=0.9),
    )  # fmt: skip
    shield = DynamicShield.from_spec(spec, ENV)
    assert shield.events == ("col",)
    obs = np.zeros((2, 3, LAYOUT.obs_dim))
    obs[..., LAYOUT.rays] = 1.5
    obs[..., LAYOUT.others] = 3.0
    obs[0, 2, LAYOUT.target] = [0.6, 0.0]  # within 1.0 of the target: "unsafe"
    obs[1, :, LAYOUT.target] = [5.0, 0.0]
    obs[0, :2, LAYOUT.target] = [5.0, 0.0]
    decision = shield.apply(obs, np.ones((2, 3, 2)), np.array([1.0]), "intervene")
    np.testing.assert_array_equal(decision.overridden, [[False, False, True], [False] * 3])
    np.testing.assert_array_equal(decision.actions[0, 2], [0.0, 0.0])  # nothing to repel


def test_sailr_rule() -> None:
    q_action = np.array([0.5, 0.3, 0.21, 0.0])
    q_backup = np.array([0.1, 0.2, 0.1, 0.4])
    # advantages 0.4, 0.1, 0.11, -0.4 against eta 0.1: strictly greater intervenes.
    np.testing.assert_array_equal(
        sailr_intervene(q_action, q_backup, 0.1), [True, False, True, False]
    )
    np.testing.assert_array_equal(
        sailr_intervene(q_action, q_backup, 0.0), [True, True, True, False]
    )
    assert sailr_intervene(np.zeros((4, 3)), np.zeros((4, 3)), 0.0).shape == (4, 3)
    with pytest.raises(ValueError):
        sailr_intervene(q_action, q_backup, -1.0)
    proposed, backup = np.zeros((1, 2, 2)), np.ones((1, 2, 2))
    np.testing.assert_array_equal(
        sailr_actions(proposed, backup, np.array([[True, False]])), [[[1, 1], [0, 0]]]
    )


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["terminate", "intervene"]))
def test_fused_path_equals_general_path(seed, mode) -> None:
    # Wrapping the built-ins hides them from the one-pass kernel: the general path runs.
    from dsmarl.shield.backup import repulsive_field
    from dsmarl.shield.metrics import agent_clearance_metric, obstacle_clearance_metric

    general = DynamicShield(
        [("cross", lambda o, a, c: agent_clearance_metric(o, a, c)),
         ("col", lambda o, a, c: obstacle_clearance_metric(o, a, c))],
        lambda o, c, s: repulsive_field(o, c, s), BackupSpec(), SHIELD.context,
    )  # fmt: skip
    one_pass = DynamicShield(
        [("cross", agent_clearance_metric), ("col", obstacle_clearance_metric)],
        repulsive_field, BackupSpec(), SHIELD.context,
    )  # fmt: skip
    assert general._fused_args is None and one_pass._fused_args is not None
    rng = np.random.default_rng(seed)
    obs, actions = observations(rng, 16), rng.uniform(-1.3, 1.3, (16, 3, 2))
    th = rng.uniform(0, 1, 2)
    a = general.apply(obs, actions, th, mode, with_values=True)
    b = one_pass.apply(obs, actions, th, mode, with_values=True)
    assert general.apply(obs, actions, th, mode).values is None  # the same on both paths
    for field in ("actions", "unsafe", "terminate", "overridden", "values"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([0, 1, -1]), st.booleans())
def test_fused_cross_verdict_at_the_threshold(seed, ulps, negative) -> None:
    # The built-in kernel skips the exact I_cross for clearly distant neighbours; at a threshold
    # on (or one ulp from) an agent's exact I_cross its verdict must still be I_cross <= th.
    rng = np.random.default_rng(seed)
    obs, actions = observations(rng, 8), rng.uniform(-1.2, 1.2, (8, 3, 2))
    if negative:  # neighbours close and approaching: I_cross < 0, a negative threshold
        obs[..., LAYOUT.others] *= 0.05
    values = SHIELD.evaluate(obs, actions)
    b, i = rng.integers(8), rng.integers(3)
    th_cross = values[b, i, 1]
    for _ in range(abs(ulps)):
        th_cross = np.nextafter(th_cross, np.inf if ulps > 0 else -np.inf)
    th = np.array([-10.0, th_cross])  # col never unsafe
    decision = SHIELD.apply(obs, actions, th, "intervene")
    np.testing.assert_array_equal(decision.unsafe[..., 1], values[..., 1] <= th_cross)
    assert decision.unsafe[b, i, 1] == (ulps >= 0)
