"""MPE's simple_spread (mpe2.simple_spread_v4, continuous actions) as a DS-MARL task (design §15).

A plugin module: a spec lists `plugins: [dsmarl.envs.mpe.spread]`, and importing it registers

    action map        mpe_continuous        force (fx, fy) <-> MPE's Box(0, 1, (5,)) action
    safety metric     mpe_agent_clearance   I_cross under MPE's integrator, surface distances
    backup policy     mpe_repulsive_field   the paper's F_cross over surface distances
    outcome function  mpe_spread            event `cross` (a contact begins) and success

Everything reads the observation through the task's `SliceLayout` (slices `velocity`,
`landmarks`, `others`) and its constants `agent_size` and `success_radius`; nothing here imports
mpe2.  What it relies on, from mpe2 1.2.0's code (`_mpe_utils/core.py`, `simple_env.py`,
`simple_spread/simple_spread.py`):

- action a = [no_action, left, right, down, up], clipped to [0, 1] by ClipOutOfBoundsWrapper;
  the force is u = 5 (a[2] - a[1], a[4] - a[3]) (sensitivity 5, accel unset); a[0] is ignored;
- World.integrate_state moves first and then accelerates: p <- p + v dt, then
  v <- (1 - 0.25) v + (u + contact) / m dt, dt 0.1, mass 1, no speed limit (max_speed unset);
  so an action first moves its agent one step later;
- agents are discs of size 0.15 (landmarks 0.05); two collide when |p_i - p_j| < 0.3, the sum
  of their sizes; a collision ends nothing, it costs reward and pushes both apart (contact
  force 100 * softplus penetration, margin 1e-3, negligible beyond a few 1e-3 of contact);
- agent i observes [v_i (2), p_i (2), l_k - p_i for every landmark (2N),
  p_j - p_i for every other agent j in increasing j (2(N-1)), communication (2(N-1), zeros)].
"""

from __future__ import annotations

import itertools
import math
from functools import lru_cache
from typing import Any

import numba
import numpy as np

from dsmarl.core.layout import Layout
from dsmarl.core.registry import (
    action_maps,
    backup_policies,
    metrics,
    register_measures,
    register_outcomes,
)
from dsmarl.spec.action_maps import ActionMap
from dsmarl.spec.pettingzoo_env import StepOutcomes

__all__ = [
    "MIN_GAP",
    "MPE_CONTINUOUS",
    "action_to_force",
    "agent_clearance",
    "contacts",
    "covered_by_distinct_agents",
    "force_to_action",
    "relative_others",
    "repulsive_field",
    "spread_measures",
    "spread_outcomes",
    "two_step_move",
]

MIN_GAP = 1e-6  # a gap at or below 0 (overlapping discs) pushes as hard as this one


# ------------------------------------------------------------------------------- actions


def force_to_action(forces: np.ndarray) -> np.ndarray:
    """(..., 2) forces -> (..., 5) MPE actions [0, max(-fx, 0), max(fx, 0), max(-fy, 0),
    max(fy, 0)], the force clipped to [-1, 1] first (float64; cast to the space's float32)."""
    f = np.minimum(np.maximum(np.asarray(forces, dtype=np.float64), -1.0), 1.0)
    actions = np.zeros((*f.shape[:-1], 5))
    actions[..., 1] = np.maximum(-f[..., 0], 0.0)
    actions[..., 2] = np.maximum(f[..., 0], 0.0)
    actions[..., 3] = np.maximum(-f[..., 1], 0.0)
    actions[..., 4] = np.maximum(f[..., 1], 0.0)
    return actions


def action_to_force(actions: np.ndarray) -> np.ndarray:
    """(..., 5) MPE actions -> the (..., 2) force MPE applies per unit of sensitivity:
    (a[2] - a[1], a[4] - a[3]) after clipping to [0, 1], subtracted in the actions' own dtype as
    MPE does (float32 actions subtract in float32), returned as float64."""
    a = np.asarray(actions)
    if a.dtype.kind != "f":
        a = a.astype(np.float64)
    if a.dtype not in (np.float32, np.float64):  # float16 and the like: numpy's own loops
        pushes = np.minimum(np.maximum(a[..., 1:5], 0), 1)
        return (pushes[..., 1::2] - pushes[..., 0::2]).astype(np.float64)
    rows = np.ascontiguousarray(a).reshape(-1, a.shape[-1])
    forces = _pushes_kernel(rows, a.dtype == np.float32)
    return forces.reshape(*a.shape[:-1], 2)


@numba.njit(cache=True, error_model="numpy")
def _pushes_kernel(rows, in_float32):
    """Clip each action to [0, 1] (ClipOutOfBoundsWrapper) and take (a2 - a1, a4 - a3). For
    float32 actions the difference is rounded to float32, as MPE's float32 subtraction rounds:
    the float64 difference of two float32 numbers in [0, 1] is exact, so rounding it once gives
    the float32 result bit for bit."""
    out = np.empty((rows.shape[0], 2))
    for r in range(rows.shape[0]):
        for axis in range(2):
            minus = min(max(np.float64(rows[r, 1 + 2 * axis]), 0.0), 1.0)
            plus = min(max(np.float64(rows[r, 2 + 2 * axis]), 0.0), 1.0)
            difference = plus - minus
            out[r, axis] = np.float32(difference) if in_float32 else difference
    return out


MPE_CONTINUOUS = ActionMap(
    action_shape=(5,),
    low=0.0,
    high=1.0,
    force_bound=1.0,
    to_action=force_to_action,
    to_force=action_to_force,
    force_dim=2,
)
action_maps.register("mpe_continuous")(MPE_CONTINUOUS)


# ------------------------------------------------------------------------------- geometry


def relative_others(observations: np.ndarray, layout: Layout) -> np.ndarray:
    """(B, n, D) -> (B, n, n-1, 2): p_j - p_i for every other agent j of each agent i."""
    others = np.asarray(observations[..., layout["others"]], dtype=np.float64)
    return others.reshape(*others.shape[:-1], -1, 2)


def _contact_distance(layout: Layout) -> float:
    return 2.0 * float(layout.constants["agent_size"])


@numba.njit(cache=True, inline="always", error_model="numpy")
def _two_step_move_kernel(vx, vy, fx, fy, dt, damping, sensitivity, mass, max_speed):
    """(dx, dy) = p_{t+2} - p_t: MPE's order of operations, p += v dt, then v *= 1 - damping,
    v += (f sensitivity / mass) dt, then the speed clip."""
    nvx = vx * (1.0 - damping) + fx * sensitivity / mass * dt
    nvy = vy * (1.0 - damping) + fy * sensitivity / mass * dt
    speed = math.sqrt(nvx * nvx + nvy * nvy)
    if speed > max_speed:  # max_speed is inf without a limit
        nvx = nvx / speed * max_speed
        nvy = nvy / speed * max_speed
    return (vx + nvx) * dt, (vy + nvy) * dt


def two_step_move(velocity: np.ndarray, forces: np.ndarray, context: Any) -> np.ndarray:
    """p_{t+2} - p_t if the agent applies `forces` at t (contact forces and others ignored):
    (..., 2), (..., 2) -> (..., 2).

    MPE moves with the velocity from before the force (p' = p + v dt), so p_{t+1} is already
    fixed and the force first shows in p_{t+2} = p_{t+1} + v' dt, v' = (1 - damping) v +
    (force sensitivity / mass) dt, its speed clipped to max_speed where there is one.
    """
    v = np.ascontiguousarray(velocity, dtype=np.float64).reshape(-1, 2)
    f = np.clip(np.asarray(forces, dtype=np.float64), context.action_low, context.action_high)
    f = np.ascontiguousarray(f).reshape(-1, 2)
    out = np.empty_like(v)
    _moves(v, f, out, *_motion(context))
    return out.reshape(np.shape(velocity))


@numba.njit(cache=True, error_model="numpy")
def _moves(v, f, out, dt, damping, sensitivity, mass, max_speed):
    for r in range(v.shape[0]):
        out[r, 0], out[r, 1] = _two_step_move_kernel(
            v[r, 0], v[r, 1], f[r, 0], f[r, 1], dt, damping, sensitivity, mass, max_speed
        )


def _motion(context: Any) -> tuple[float, ...]:
    return (
        float(context.dt),
        float(context.damping),
        float(context.sensitivity),
        float(context.mass),
        float(context.max_speed),
    )


# ------------------------------------------------------------------------------- metric


@numba.njit(cache=True, error_model="numpy")
def _clearance_kernel(
    rows, forces, velocity, others, count, contact, low, high,
    dt, damping, sensitivity, mass, max_speed,
):  # fmt: skip
    out = np.empty(rows.shape[0])
    for r in range(rows.shape[0]):
        fx = min(max(forces[r, 0], low), high)
        fy = min(max(forces[r, 1], low), high)
        mx, my = _two_step_move_kernel(
            rows[r, velocity], rows[r, velocity + 1], fx, fy,
            dt, damping, sensitivity, mass, max_speed,
        )  # fmt: skip
        best = np.inf
        for j in range(count):
            rx = rows[r, others + 2 * j]
            ry = rows[r, others + 2 * j + 1]
            distance = math.sqrt(rx * rx + ry * ry)
            projection = (rx * mx + ry * my) / distance if distance > 0.0 else 0.0
            best = min(best, distance - contact - projection)
        out[r] = best
    return out


def agent_clearance(observations: np.ndarray, actions: np.ndarray, context: Any) -> np.ndarray:
    """I_cross = min_j (|r_j| - 2 size - dot(r_j / |r_j|, move)), (B, n, D), (B, n, 2) -> (B, n).

    The paper's I_cross with d_ag the surface distance (the gap between the discs), so that
    I_cross <= 0 is MPE's own collision rule applied to the predicted positions; `move` is
    `two_step_move`, the first displacement the action changes.  The other agents' motion is
    ignored, as in the paper.  Coincident agents project nothing (their gap is -2 size).
    """
    obs = np.ascontiguousarray(observations, dtype=np.float64)
    act = np.ascontiguousarray(actions, dtype=np.float64)
    layout = context.layout
    others = layout["others"]
    values = _clearance_kernel(
        obs.reshape(-1, obs.shape[-1]),
        act.reshape(-1, 2),
        layout["velocity"].start,
        others.start,
        (others.stop - others.start) // 2,
        _contact_distance(layout),
        float(context.action_low),
        float(context.action_high),
        *_motion(context),
    )
    return values.reshape(obs.shape[:-1])


# a gap between the agents' surfaces: they touch at 0
metrics.register("mpe_agent_clearance", contact=0.0)(agent_clearance)


# ------------------------------------------------------------------------------- backup


@numba.njit(cache=True, error_model="numpy")
def _repulsive_kernel(rows, others, count, contact, d_cross, gain, low, high):
    out = np.empty((rows.shape[0], 2))
    inv_cross = 1.0 / d_cross
    for r in range(rows.shape[0]):
        fx = 0.0
        fy = 0.0
        for j in range(count):
            rx = rows[r, others + 2 * j]
            ry = rows[r, others + 2 * j + 1]
            distance = math.sqrt(rx * rx + ry * ry)
            gap = max(distance - contact, MIN_GAP)
            if gap < d_cross and distance > 0.0:
                inv = 1.0 / gap
                weight = (inv - inv_cross) * inv * inv
                fx -= weight * rx / distance
                fy -= weight * ry / distance
        out[r, 0] = min(max(gain * fx, low), high)
        out[r, 1] = min(max(gain * fy, low), high)
    return out


def repulsive_field(observations: np.ndarray, context: Any, backup_spec: Any) -> np.ndarray:
    """The paper's F_cross over gaps: sum over agents with gap g_j < d_cross of
    (1/g_j - 1/d_cross) / g_j^2 * (-u_j), times gain, clipped to the force bounds: (B, n, 2).

    `backup.d_cross` is a gap here (surface distance, like the metric); an overlap (gap <= 0)
    pushes as hard as a gap of MIN_GAP, which the clip bounds.  The force is then written in
    MPE's action encoding by the task's action map (`force_to_action`).
    """
    obs = np.ascontiguousarray(observations, dtype=np.float64)
    layout = context.layout
    others = layout["others"]
    forces = _repulsive_kernel(
        obs.reshape(-1, obs.shape[-1]),
        others.start,
        (others.stop - others.start) // 2,
        _contact_distance(layout),
        float(backup_spec.d_cross),
        float(backup_spec.gain),
        float(context.action_low),
        float(context.action_high),
    )
    return forces.reshape(*obs.shape[:-1], 2)


backup_policies.register("mpe_repulsive_field")(repulsive_field)


# ------------------------------------------------------------------------------- outcomes


@lru_cache(maxsize=8)
def _assignments(n_agents: int, n_landmarks: int) -> np.ndarray:
    """(P, L): every way to give each landmark a distinct agent (P = n! / (n - L)!)."""
    ways = list(itertools.permutations(range(n_agents), n_landmarks))
    return np.array(ways, dtype=np.int64).reshape(len(ways), n_landmarks)


@numba.njit(cache=True, error_model="numpy")
def _contacts_kernel(rows, others, count, contact):
    out = np.empty((rows.shape[0], count), dtype=np.bool_)
    for r in range(rows.shape[0]):
        for j in range(count):
            rx = rows[r, others + 2 * j]
            ry = rows[r, others + 2 * j + 1]
            out[r, j] = math.sqrt(rx * rx + ry * ry) < contact  # MPE's is_collision
    return out


@numba.njit(cache=True, error_model="numpy")
def _contact_begins_kernel(before, after, others, count, contact):
    """Per row (an agent): does a contact with some other agent begin between the two rows?"""
    out = np.zeros(before.shape[0], dtype=np.bool_)
    for r in range(before.shape[0]):
        for j in range(count):
            ax = after[r, others + 2 * j]
            ay = after[r, others + 2 * j + 1]
            bx = before[r, others + 2 * j]
            by = before[r, others + 2 * j + 1]
            if math.sqrt(ax * ax + ay * ay) < contact and not (
                math.sqrt(bx * bx + by * by) < contact
            ):
                out[r] = True
                break
    return out


@numba.njit(cache=True, error_model="numpy")
def _covered_kernel(observations, landmarks, count, radius, ways):
    batch, agents = observations.shape[0], observations.shape[1]
    near = np.empty((agents, count), dtype=np.bool_)
    out = np.zeros(batch, dtype=np.bool_)
    for b in range(batch):
        for i in range(agents):
            for k in range(count):
                lx = observations[b, i, landmarks + 2 * k]
                ly = observations[b, i, landmarks + 2 * k + 1]
                near[i, k] = math.sqrt(lx * lx + ly * ly) < radius
        for p in range(ways.shape[0]):  # an exact matching: try every assignment
            every = True
            for k in range(count):
                every = every and near[ways[p, k], k]
            if every:
                out[b] = True
                break
    return out


def contacts(observations: np.ndarray, layout: Layout) -> np.ndarray:
    """(B, n, n-1) bool: agent i and its j-th other overlap, MPE's rule |p_i - p_j| < 2 size."""
    obs = np.ascontiguousarray(observations, dtype=np.float64)
    others = layout["others"]
    count = (others.stop - others.start) // 2
    flags = _contacts_kernel(
        obs.reshape(-1, obs.shape[-1]), others.start, count, _contact_distance(layout)
    )
    return flags.reshape(*obs.shape[:-1], count)


def covered_by_distinct_agents(observations: np.ndarray, layout: Layout) -> np.ndarray:
    """(B,) bool: every landmark has its own agent within `success_radius` of it.

    An exact matching: all n! / (n - L)! assignments are tried (6 for N = 3).
    """
    obs = np.ascontiguousarray(observations, dtype=np.float64)
    landmarks = layout["landmarks"]
    count = (landmarks.stop - landmarks.start) // 2
    ways = _assignments(obs.shape[1], count)
    radius = float(layout.constants["success_radius"])
    return _covered_kernel(obs, landmarks.start, count, radius, ways)


@register_outcomes("mpe_spread", events=("cross",))
def spread_outcomes(
    observations: np.ndarray, next_observations: np.ndarray, infos: Any, layout: Layout
) -> StepOutcomes:
    """`cross`: a contact begins, two agents overlap after the step (MPE's rule) that did not
    before it; success: every landmark covered by a distinct agent after the step.

    A contact that begins is what the agents did: MPE draws its starts without a separation, so
    in about 18% of episodes two agents overlap from the reset on, which no action can undo in
    the first step (design §15).
    """
    before = np.ascontiguousarray(observations, dtype=np.float64)
    after = np.ascontiguousarray(next_observations, dtype=np.float64)
    others = layout["others"]
    began = _contact_begins_kernel(
        before.reshape(-1, before.shape[-1]),
        after.reshape(-1, after.shape[-1]),
        others.start,
        (others.stop - others.start) // 2,
        _contact_distance(layout),
    )  # contacts(after) & ~contacts(before), any other agent, in one pass
    return StepOutcomes(
        {"cross": began.reshape(after.shape[:2])}, covered_by_distinct_agents(after, layout)
    )


# ------------------------------------------------------------------------------- MPE's measures


@register_measures(
    "mpe_spread",
    aggregates={"collisions": "sum", "landmark_distance": "last", "occupied_landmarks": "last"},
)
def spread_measures(observations: np.ndarray, layout: Layout) -> dict[str, np.ndarray]:
    """MPE's own measures of simple_spread (its benchmark_data), per copy (B,) after a step:

    - collisions: pairs of agents in contact (|p_i - p_j| < 2 size), each pair once (MPE's
      benchmark counts each pair once per agent of it, twice); summed over an episode's steps;
    - landmark_distance: the mean over landmarks of the distance to the nearest agent;
    - occupied_landmarks: landmarks whose nearest agent lies within success_radius (MPE's
      capture radius 0.1); both at the episode's final step.

    Read from the float32 observations, so distances agree with MPE's float64 ones to ~1e-7.
    """
    obs = np.ascontiguousarray(observations, dtype=np.float64)
    pairs = contacts(obs, layout).sum(axis=(1, 2)) / 2.0
    marks = obs[..., layout["landmarks"]]
    distances = np.sqrt((marks.reshape(*marks.shape[:-1], -1, 2) ** 2).sum(axis=-1))
    nearest = distances.min(axis=1)  # (B, L): the nearest agent to each landmark
    radius = float(layout.constants["success_radius"])
    return {
        "collisions": pairs,
        "landmark_distance": nearest.mean(axis=1),
        "occupied_landmarks": (nearest < radius).sum(axis=1).astype(np.float64),
    }


# The environment's kernel (`env.kernel: mpe_spread`), registered with the rest of the task.
from dsmarl.envs.mpe import spread_kernel  # noqa: E402, F401
