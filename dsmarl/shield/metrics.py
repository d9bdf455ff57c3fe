"""Safety metrics I_m(o_i, a_i) (paper §II.A, design §3), scalar and vectorized.

    move    = the displacement agent i makes in one step if it applies a_i (its motion model)
    I_col   = min_k (d_obs_k - dot(u_k, move))       u_k: unit direction of ray k
    I_cross = min_j (d_ag_j  - dot(u_j, move))       u_j: unit vector from agent i to agent j

An action is unsafe by threshold for category m when I_m <= th_m.

Action bounds.  The environment clips each action to [-max_force, max_force]^2 before its motion
model, so the *vectorized* metrics clip the proposed action to [context.action_low,
context.action_high] first and then call the very same kernels as the scalar functions; the
scalar `displacement` takes the action as given (callers pass an in-bounds force).

Registered metric signature (what a spec's `metric:` names; vectorized over every
(environment, agent) pair, no Python loop):

    metric(observations: (B, n, D) float64, actions: (B, n, A) float64,
           context: ShieldContext) -> (B, n) float64

(A = context.action_dim: 2 for the flocking task's force, whose metrics here are; the whole
contract, for any task: docs/pettingzoo.md.)

Adding a category from user code (a module listed under the spec's `plugins:`):

    import numpy as np
    from dsmarl.spec import register_metric

    @register_metric("target_distance")
    def target_distance(observations, actions, context):
        # distance to the target centre: unsafe (by threshold) when it is <= th
        return np.linalg.norm(observations[..., context.layout.target], axis=-1)

and in the spec: `categories: [{name: far, metric: target_distance, event: col, threshold:
{initial: 0.2}}]` (`event` names the real unsafety the environment reports for the category).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from dsmarl.core.registry import metrics
from dsmarl.shield.prior_knowledge import ShieldContext

__all__ = [
    "agent_clearance",
    "agent_clearance_kernel",
    "agent_clearance_metric",
    "displacement",
    "displacement_kernel",
    "obstacle_clearance",
    "obstacle_clearance_kernel",
    "obstacle_clearance_metric",
]


# ---------------------------------------------------------------- scalar kernels (numba)


@numba.njit(cache=True, inline="always", error_model="numpy")
def displacement_kernel(vx, vy, ax, ay, dt, damping, sensitivity, mass, max_speed):
    """(dx, dy): v' = (1-damping) v + (a sensitivity / mass) dt, |v'| clipped, move = v' dt."""
    # Same operation order as the environment's step kernel, so that the predicted move is the
    # move the environment makes, to the last bit.
    keep = 1.0 - damping
    gain = sensitivity / mass * dt
    nvx = keep * vx + ax * gain
    nvy = keep * vy + ay * gain
    speed2 = nvx * nvx + nvy * nvy
    # A select, not a branch (whether the speed clips is unpredictable, and a select lets the
    # batch loops vectorize); multiplying by 1.0 changes no bit.
    scale = max_speed / math.sqrt(speed2) if speed2 > max_speed * max_speed else 1.0
    return nvx * scale * dt, nvy * scale * dt


# The per-agent kernels read agent r's numbers from row r of a 2-D array (the (B*n, D)
# observations, or a 1-row array in the scalar API) at a column offset: slicing a view per agent
# inside a numba loop costs reference counting and made the batch kernels ~1.5x slower.


@numba.njit(cache=True, inline="always", error_model="numpy")
def ray_term(distance, ux, uy, mx, my):
    """One ray's d_obs_k - dot(u_k, move)."""
    return distance - (ux * mx + uy * my)


@numba.njit(cache=True, inline="always", error_model="numpy")
def agent_term(rx, ry, mx, my):
    """One agent's d_ag_j - dot(u_j, move), from r_j = p_j - p_i."""
    distance = math.sqrt(rx * rx + ry * ry)
    # Two coincident agents have no direction between them; the projection is then 0.
    projection = (rx * mx + ry * my) / distance if distance > 0.0 else 0.0
    return distance - projection


@numba.njit(cache=True, inline="always", error_model="numpy")
def obstacle_clearance_kernel(rows, r, start, ray_directions, mx, my):
    """I_col for agent r: ray distances rows[r, start:start+K], ray_directions (K, 2)."""
    best = np.inf
    for k in range(ray_directions.shape[0]):
        # min() is branch-free: which ray is nearest is unpredictable.
        best = min(best, ray_term(rows[r, start + k], ray_directions[k, 0],
                                  ray_directions[k, 1], mx, my))  # fmt: skip
    return best


@numba.njit(cache=True, inline="always", error_model="numpy")
def agent_clearance_kernel(rows, r, start, count, mx, my):
    """I_cross for agent r from `count` relative positions p_j - p_i stored as
    rows[r, start:start+2*count] = [x0, y0, x1, y1, ...] (the observation's layout)."""
    best = np.inf
    for j in range(count):
        best = min(best, agent_term(rows[r, start + 2 * j], rows[r, start + 2 * j + 1], mx, my))
    return best


# ---------------------------------------------------------------- public scalar functions


def displacement(
    velocity: np.ndarray,
    action: np.ndarray,
    *,
    dt: float,
    damping: float,
    sensitivity: float,
    mass: float,
    max_speed: float,
) -> np.ndarray:
    """The displacement (2,) of one step from `velocity` (2,) under force `action` (2,).

    The action is used as given (not clipped); the environment and the vectorized metrics clip
    it to the action bounds first.
    """
    vx, vy = (float(x) for x in np.asarray(velocity, dtype=np.float64).reshape(2))
    ax, ay = (float(x) for x in np.asarray(action, dtype=np.float64).reshape(2))
    dx, dy = displacement_kernel(vx, vy, ax, ay, dt, damping, sensitivity, mass, max_speed)
    return np.array([dx, dy])


def obstacle_clearance(
    ray_distances: np.ndarray, ray_directions: np.ndarray, move: np.ndarray
) -> float:
    """I_col = min_k (ray_distances[k] - dot(ray_directions[k], move)); +inf with no rays."""
    distances = np.ascontiguousarray(ray_distances, dtype=np.float64).reshape(-1)
    directions = np.ascontiguousarray(ray_directions, dtype=np.float64).reshape(-1, 2)
    if directions.shape[0] != distances.shape[0]:
        raise ValueError(
            f"{distances.shape[0]} ray distances but {directions.shape[0]} ray directions"
        )
    mx, my = (float(x) for x in np.asarray(move, dtype=np.float64).reshape(2))
    return float(obstacle_clearance_kernel(distances.reshape(1, -1), 0, 0, directions, mx, my))


def agent_clearance(relative_positions: np.ndarray, move: np.ndarray) -> float:
    """I_cross = min_j (|r_j| - dot(r_j / |r_j|, move)), r_j = p_j - p_i; +inf with no agents."""
    relative = np.ascontiguousarray(relative_positions, dtype=np.float64).reshape(-1)
    if relative.shape[0] % 2:
        raise ValueError("relative_positions must have shape (J, 2)")
    mx, my = (float(x) for x in np.asarray(move, dtype=np.float64).reshape(2))
    count = relative.shape[0] // 2
    return float(agent_clearance_kernel(relative.reshape(1, -1), 0, 0, count, mx, my))


# ---------------------------------------------------------------- vectorized kernels


@numba.njit(cache=True, inline="always", error_model="numpy")
def _clip(value, low, high):
    return min(max(value, low), high)


@numba.njit(cache=True, inline="always", error_model="numpy")
def row_move(rows, actions, r, vel, dt, damping, sensitivity, mass, max_speed, low, high):
    """Agent r's displacement from its velocity rows[r, vel:vel+2] and clipped action."""
    ax = _clip(actions[r, 0], low, high)
    ay = _clip(actions[r, 1], low, high)
    return displacement_kernel(
        rows[r, vel], rows[r, vel + 1], ax, ay, dt, damping, sensitivity, mass, max_speed
    )


@numba.njit(cache=True, error_model="numpy")
def _obstacle_clearance_batch(
    rows, actions, ray_start, directions, vel, dt, damping, sensitivity, mass, max_speed, low, high
):
    out = np.empty(rows.shape[0])
    for r in range(rows.shape[0]):
        mx, my = row_move(
            rows, actions, r, vel, dt, damping, sensitivity, mass, max_speed, low, high
        )
        out[r] = obstacle_clearance_kernel(rows, r, ray_start, directions, mx, my)
    return out


@numba.njit(cache=True, error_model="numpy")
def _agent_clearance_batch(
    rows, actions, others_start, n_others, vel, dt, damping, sensitivity, mass, max_speed, low, high
):
    out = np.empty(rows.shape[0])
    for r in range(rows.shape[0]):
        mx, my = row_move(
            rows, actions, r, vel, dt, damping, sensitivity, mass, max_speed, low, high
        )
        out[r] = agent_clearance_kernel(rows, r, others_start, n_others, mx, my)
    return out


def _as_batch(observations: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    obs = np.ascontiguousarray(observations, dtype=np.float64)
    act = np.ascontiguousarray(actions, dtype=np.float64)
    if obs.ndim != 3 or act.shape != (*obs.shape[:2], 2):
        raise ValueError(
            f"observations (B, n, D) and actions (B, n, 2) expected, got {obs.shape}, {act.shape}"
        )
    return obs, act


# Clearances from the agent's centre: an obstacle is touched at one agent radius, another agent
# at two (design §4, "thresholds that stop at contact").
@metrics.register_builtin("obstacle_clearance", contact=lambda task: task.agent_radius)
def obstacle_clearance_metric(
    observations: np.ndarray, actions: np.ndarray, context: ShieldContext
) -> np.ndarray:
    """I_col for every (environment, agent): (B, n, D), (B, n, 2) -> (B, n)."""
    obs, act = _as_batch(observations, actions)
    c = context
    return _obstacle_clearance_batch(
        obs.reshape(-1, obs.shape[2]),
        act.reshape(-1, 2),
        c.layout.rays.start,
        np.array(c.layout.ray_directions, dtype=np.float64),  # writable: one numba type
        c.layout.velocity.start,
        c.dt,
        c.damping,
        c.sensitivity,
        c.mass,
        c.max_speed,
        c.action_low,
        c.action_high,
    ).reshape(obs.shape[:2])


@metrics.register_builtin("agent_clearance", contact=lambda task: 2 * task.agent_radius)
def agent_clearance_metric(
    observations: np.ndarray, actions: np.ndarray, context: ShieldContext
) -> np.ndarray:
    """I_cross for every (environment, agent): (B, n, D), (B, n, 2) -> (B, n)."""
    obs, act = _as_batch(observations, actions)
    c = context
    return _agent_clearance_batch(
        obs.reshape(-1, obs.shape[2]),
        act.reshape(-1, 2),
        c.layout.others.start,
        c.layout.n_agents - 1,
        c.layout.velocity.start,
        c.dt,
        c.damping,
        c.sensitivity,
        c.mass,
        c.max_speed,
        c.action_low,
        c.action_high,
    ).reshape(obs.shape[:2])
