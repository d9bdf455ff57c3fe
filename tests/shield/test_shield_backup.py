"""The repulsive backup policy: hand-computed cases, the vectorized kernel, properties."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from dsmarl.shield import ShieldContext
from dsmarl.shield.backup import repulsive_action, repulsive_field
from dsmarl.spec import BackupSpec, EnvSpec, backup_policies

FOUR = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
FAR = np.full(4, 1.5)
NOBODY = np.zeros((0, 2))
PARAMS = {"d_col": 0.9, "d_cross": 0.6, "gain": 1.0, "action_low": -1.0, "action_high": 1.0}


def act(rays=FAR, directions=FOUR, relative=NOBODY, **kw) -> np.ndarray:
    return repulsive_action(np.asarray(rays, float), directions, np.asarray(relative, float),
                            **{**PARAMS, **kw})  # fmt: skip


def test_one_ray_within_range() -> None:
    # d = 0.5: (1/0.5 - 1/0.9) / 0.25 = 3.5556, pushing along -u = (-1, 0).
    weight = (2 - 1 / 0.9) / 0.25
    np.testing.assert_allclose(act([0.5, 1.5, 1.5, 1.5], gain=0.1), [-0.1 * weight, 0])
    np.testing.assert_allclose(act([0.5, 1.5, 1.5, 1.5]), [-1, 0])  # gain 1: clipped


def test_one_agent_within_range() -> None:
    # An agent 0.3 above: (1/0.3 - 1/0.6) / 0.09 = 18.52, pushing down.
    weight = (1 / 0.3 - 1 / 0.6) / 0.09
    np.testing.assert_allclose(act(relative=[(0, 0.3)], gain=0.01), [0, -0.01 * weight])
    # Diagonal neighbour at distance 0.5: push along -(0.6, 0.8).
    weight = (2 - 1 / 0.6) / 0.25
    np.testing.assert_allclose(
        act(relative=[(0.3, 0.4)], gain=0.1), [-0.1 * weight * 0.6, -0.1 * weight * 0.8]
    )


def test_rays_and_agents_add_up() -> None:
    w_ray = (1 / 0.6 - 1 / 0.9) / 0.36  # ray 1 (up) at 0.6
    w_agent = (1 / 0.4 - 1 / 0.6) / 0.16  # agent 0.4 to the left
    expected = [0.05 * w_agent, -0.05 * w_ray]
    np.testing.assert_allclose(act([1.5, 0.6, 1.5, 1.5], relative=[(-0.4, 0)], gain=0.05), expected)


def test_opposite_equal_rays_cancel() -> None:
    np.testing.assert_allclose(act([0.5, 1.5, 0.5, 1.5]), [0, 0], atol=1e-12)


def test_nothing_within_range_gives_zero() -> None:
    assert np.array_equal(act(), [0.0, 0.0])
    # Exactly at d_col / d_cross is not within (strict <).
    assert np.array_equal(act([0.9, 0.9, 1.5, 1.5], relative=[(0.6, 0), (0, -0.6)]), [0, 0])
    assert np.array_equal(act(relative=[(1.0, 0.0), (0.0, 2.0)]), [0, 0])


def test_zero_distance_is_finite_and_clipped() -> None:
    out = act([0.0, 1.5, 1.5, 1.5])
    np.testing.assert_array_equal(out, [-1.0, 0.0])
    # Coincident agents have no direction: no push from them.
    assert np.array_equal(act(relative=[(0.0, 0.0)]), [0, 0])


def test_asymmetric_bounds() -> None:
    np.testing.assert_allclose(
        act([0.5, 1.5, 1.5, 1.5], action_low=-0.25, action_high=2.0), [-0.25, 0]
    )


CONTEXT = ShieldContext.from_env_spec(EnvSpec())


def test_registered_vectorized_matches_scalar() -> None:
    assert backup_policies.get("repulsive_field") is repulsive_field
    layout = CONTEXT.layout
    rng = np.random.default_rng(2)
    obs = rng.uniform(-1, 1, (32, 3, layout.obs_dim))
    obs[..., layout.rays] = rng.uniform(0, 1.5, (32, 3, 7))
    spec = BackupSpec(gain=0.05)
    out = repulsive_field(obs, CONTEXT, spec)
    assert out.shape == (32, 3, 2)
    for b in range(32):
        for i in range(3):
            o = obs[b, i]
            expected = repulsive_action(
                o[layout.rays], layout.ray_directions, o[layout.others].reshape(-1, 2),
                d_col=0.9, d_cross=0.6, gain=0.05, action_low=-1.0, action_high=1.0,
            )  # fmt: skip
            np.testing.assert_array_equal(out[b, i], expected)


# ------------------------------------------------------------------ properties

angles = st.floats(0, 2 * math.pi)
bounds = st.tuples(st.floats(-2, 0), st.floats(0, 2))


def unit(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


@given(angles, st.floats(0, 0.9, exclude_max=True), st.floats(0.01, 10), bounds, st.booleans())
def test_single_trigger_never_points_toward_it(angle, distance, gain, bound, is_ray) -> None:
    # One thing within range (a ray, or an agent), everything else out of range: the action's
    # component along the direction to it is <= 0 (< 0 unless clipped to 0 by a zero bound).
    low, high = bound
    u = unit(angle)
    kw = {"d_col": 0.9, "d_cross": 0.9, "gain": gain, "action_low": low, "action_high": high}
    if is_ray:
        directions = np.stack([u, unit(angle + 2.0), unit(angle + 4.0)])
        out = repulsive_action(np.array([distance, 1.5, 2.0]), directions, NOBODY, **kw)
    else:
        far_away = unit(angle + 1.0) * 3.0
        relative = np.stack([u * max(distance, 1e-3), far_away])
        out = repulsive_action(np.full(2, 1.5), FOUR[:2], relative, **kw)
    assert float(out @ u) <= 0.0
    assert low <= out[0] <= high and low <= out[1] <= high


@given(
    st.lists(st.tuples(angles, st.floats(0.05, 1.2)), min_size=1, max_size=7),
    st.lists(st.tuples(angles, st.floats(0.05, 1.0)), max_size=4),
    st.floats(0.01, 5),
    bounds,
)
def test_several_triggers_never_approached_all_at_once(rays, agents, gain, bound) -> None:
    # Provable for any number of triggers: dot(action, F) >= 0 for the unclipped force F, i.e.
    # sum_t w_t dot(action, u_t) <= 0 with w_t > 0: at least one trigger is not approached.
    low, high = bound
    d_col, d_cross = 0.9, 0.6
    directions = np.array([unit(a) for a, _ in rays])
    distances = np.array([d for _, d in rays])
    relative = np.array([unit(a) * d for a, d in agents]).reshape(-1, 2)
    out = repulsive_action(distances, directions, relative, d_col=d_col, d_cross=d_cross,
                           gain=gain, action_low=low, action_high=high)  # fmt: skip
    force = np.zeros(2)
    approach = []
    for u, d in zip(directions, distances, strict=True):
        if d < d_col:
            force -= (1 / d - 1 / d_col) / d**2 * u
            approach.append(float(out @ u))
    for r in relative:
        d = float(np.linalg.norm(r))
        if d < d_cross:
            force -= (1 / d - 1 / d_cross) / d**2 * (r / d)
            approach.append(float(out @ (r / d)))
    assert float(out @ force) >= -1e-12
    if approach:
        assert min(approach) <= 1e-12
    else:
        assert np.array_equal(out, [0.0, 0.0])


@given(
    st.lists(st.floats(0.9, 10), min_size=0, max_size=7),
    # Just beyond d_cross: unit(a) * d is off by an ulp; the exact edge is a hand case above.
    st.lists(st.tuples(angles, st.floats(0.6 + 1e-9, 10)), max_size=4),
    st.floats(0.01, 10),
)
def test_zero_when_nothing_within_range(distances, agents, gain) -> None:
    directions = np.array([unit(2 * math.pi * k / 7) for k in range(len(distances))]).reshape(-1, 2)
    relative = np.array([unit(a) * d for a, d in agents]).reshape(-1, 2)
    out = repulsive_action(np.array(distances), directions, relative, **{**PARAMS, "gain": gain})
    assert np.array_equal(out, [0.0, 0.0])
