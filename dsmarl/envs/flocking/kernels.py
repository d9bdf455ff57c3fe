"""numba kernels of the flocking task: reset, observation, one step; per environment and batched.

Every kernel works on a range [k0, k1) of environments and touches only their rows, so a `prange`
over chunks is race-free and environment k computes exactly the same floating-point operations
whatever B is, serial or parallel (no fastmath: bitwise reproducible).

Why ranges, not one call per environment: a numba call of a non-leaf function increfs and decrefs
every array argument (atomics); per environment that cost ~300 ns, more than the step itself.
Calls therefore happen once per chunk; per agent only scalar leaf functions are called.

State arrays (B leading):
    pos (B, n, 2), vel (B, n, 2), centers (B, M, 2), radii (B, M), target (B, 2),
    steps (B,) int64, rng (B,) uint64.
Task constants travel as one float64 vector `p` indexed by the constants below, which keeps every
kernel to a single compiled signature.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from dsmarl.envs.flocking.rays import IN_REACH, INSIDE, circle_status, ray_hit
from dsmarl.envs.flocking.rng import uniform

# Indices into the parameter vector p (see `pack_params`).
ARENA = 0
RADIUS = 1
MASS = 2
DT = 3
DAMPING = 4
SENSITIVITY = 5
MAX_SPEED = 6
MAX_FORCE = 7
OBST_R_MIN = 8
OBST_R_MAX = 9
OBST_X0 = 10
OBST_X1 = 11
OBST_Y0 = 12
OBST_Y1 = 13
RAY_RANGE = 14
START_X = 15
START_HW = 16
START_HH = 17
START_SEP = 18
TARGET_X = 19
TARGET_SPREAD = 20
TARGET_R = 21
MAX_STEPS = 22
W_PROGRESS = 23
W_FLOCK = 24
FLOCK_DIST = 25
W_SUCCESS = 26
W_CRASH = 27
W_OUT = 28
W_SHARED = 29
PROGRESS_R = 30
N_PARAMS = 31

# Rows of the per-environment flag array (7, B).
F_DONE = 0
F_SUCCESS = 1
F_COL = 2
F_CROSS = 3
F_OUT = 4
F_TRUNC = 5
F_SHIELD = 6
N_FLAGS = 7

# Rejection-sampling budgets: spawning must terminate even for a spec that cannot be satisfied
# (then the last draw is kept, and the task is simply harder).
_SPAWN_TRIES = 1000
_OBSTACLE_TRIES = 100


def pack_params(spec) -> np.ndarray:
    """The parameter vector of an EnvSpec."""
    p = np.zeros(N_PARAMS)
    r = spec.reward
    values = {
        ARENA: spec.arena_half_size,
        RADIUS: spec.agent_radius,
        MASS: spec.mass,
        DT: spec.dt,
        DAMPING: spec.damping,
        SENSITIVITY: spec.sensitivity,
        MAX_SPEED: spec.max_speed,
        MAX_FORCE: spec.max_force,
        OBST_R_MIN: spec.obstacle_radius_min,
        OBST_R_MAX: spec.obstacle_radius_max,
        OBST_X0: spec.obstacle_x_range[0],
        OBST_X1: spec.obstacle_x_range[1],
        OBST_Y0: spec.obstacle_y_range[0],
        OBST_Y1: spec.obstacle_y_range[1],
        RAY_RANGE: spec.ray_range,
        START_X: spec.start_x,
        START_HW: spec.start_half_width,
        START_HH: spec.start_half_height,
        START_SEP: spec.start_min_separation,
        TARGET_X: spec.target_x,
        TARGET_SPREAD: spec.target_y_spread,
        TARGET_R: spec.target_radius,
        MAX_STEPS: spec.max_steps,
        W_PROGRESS: r.progress,
        W_FLOCK: r.flock,
        FLOCK_DIST: r.flock_distance,
        W_SUCCESS: r.success,
        W_CRASH: r.crash,
        W_OUT: r.out_of_arena,
        W_SHARED: 1.0 if r.shared else 0.0,
        PROGRESS_R: r.progress_radius,
    }
    for index, value in values.items():
        p[index] = value
    return p


@njit(cache=True, error_model="numpy")
def reset_env(k, pos, vel, centers, radii, target, steps, rng, p):
    """Draw a fresh episode for environment k from its own stream (fixed draw order)."""
    n = pos.shape[1]
    target[k, 0] = p[TARGET_X]
    target[k, 1] = uniform(rng, k, -p[TARGET_SPREAD], p[TARGET_SPREAD])
    sx = p[START_X]
    hw = p[START_HW]
    hh = p[START_HH]
    sep2 = p[START_SEP] * p[START_SEP]
    for i in range(n):
        x = 0.0
        y = 0.0
        for _ in range(_SPAWN_TRIES):
            x = uniform(rng, k, sx - hw, sx + hw)
            y = uniform(rng, k, -hh, hh)
            ok = True
            for j in range(i):
                dx = x - pos[k, j, 0]
                dy = y - pos[k, j, 1]
                if dx * dx + dy * dy < sep2:
                    ok = False
                    break
            if ok:
                break
        pos[k, i, 0] = x
        pos[k, i, 1] = y
        vel[k, i, 0] = 0.0
        vel[k, i, 1] = 0.0
    for m in range(radii.shape[1]):
        cx = 0.0
        cy = 0.0
        rad = 0.0
        for _ in range(_OBSTACLE_TRIES):
            rad = uniform(rng, k, p[OBST_R_MIN], p[OBST_R_MAX])
            cx = uniform(rng, k, p[OBST_X0], p[OBST_X1])
            cy = uniform(rng, k, p[OBST_Y0], p[OBST_Y1])
            # Not overlapping the start region (grown by an agent's radius, so no agent spawns
            # in contact) nor the target circle.
            gx = max(abs(cx - sx) - hw, 0.0)
            gy = max(abs(cy) - hh, 0.0)
            clear_start = rad + p[RADIUS]
            tx = cx - target[k, 0]
            ty = cy - target[k, 1]
            clear_target = rad + p[TARGET_R]
            if (
                gx * gx + gy * gy >= clear_start * clear_start
                and tx * tx + ty * ty >= clear_target * clear_target
            ):
                break
        centers[k, m, 0] = cx
        centers[k, m, 1] = cy
        radii[k, m] = rad
    steps[k] = 0


@njit(cache=True, error_model="numpy")
def observe_range(k0, k1, pos, vel, centers, radii, target, directions, p, out):
    """Write the observations of environments [k0, k1) into out (B, n, D), in layout order."""
    n = pos.shape[1]
    n_rays = directions.shape[0]
    ray0 = 2 * n
    vel0 = ray0 + n_rays
    max_range = p[RAY_RANGE]
    for k in range(k0, k1):
        for i in range(n):
            ox = pos[k, i, 0]
            oy = pos[k, i, 1]
            out[k, i, 0] = target[k, 0] - ox
            out[k, i, 1] = target[k, 1] - oy
            c = 2
            for j in range(n):
                if j != i:
                    out[k, i, c] = pos[k, j, 0] - ox
                    out[k, i, c + 1] = pos[k, j, 1] - oy
                    c += 2
            # The same loop as rays.ray_circle_distances; keep the two identical.
            for r in range(n_rays):
                out[k, i, ray0 + r] = max_range
            for m in range(radii.shape[1]):
                fx = ox - centers[k, m, 0]
                fy = oy - centers[k, m, 1]
                status = circle_status(fx, fy, radii[k, m], max_range)
                if status == INSIDE:
                    for r in range(n_rays):
                        out[k, i, ray0 + r] = 0.0
                    break
                if status == IN_REACH:
                    for r in range(n_rays):
                        out[k, i, ray0 + r] = ray_hit(
                            fx, fy, radii[k, m], directions[r, 0], directions[r, 1],
                            out[k, i, ray0 + r],
                        )  # fmt: skip
            out[k, i, vel0] = vel[k, i, 0]
            out[k, i, vel0 + 1] = vel[k, i, 1]


@njit(cache=True, error_model="numpy")
def _reset_one(k, pos, vel, centers, radii, target, steps, rng, p, directions, out):
    reset_env(k, pos, vel, centers, radii, target, steps, rng, p)
    observe_range(k, k + 1, pos, vel, centers, radii, target, directions, p, out)


@njit(cache=True, error_model="numpy")
def step_range(
    k0, k1, pos, vel, centers, radii, target, steps, rng, p, directions,
    actions, terminate, obs_out, final_out, rewards, flags, lengths,
):  # fmt: skip
    """Advance environments [k0, k1) by one step (or end those the shield terminates); auto-reset.

    flags (N_FLAGS + 2n, B): rows F_* per environment, then n rows of per-agent `col`, then n of
    per-agent `cross`.
    """
    n = pos.shape[1]
    fmax = p[MAX_FORCE]
    keep = 1.0 - p[DAMPING]
    gain = p[SENSITIVITY] / p[MASS] * p[DT]
    vmax = p[MAX_SPEED]
    dt = p[DT]
    h = p[ARENA]
    tr2 = p[TARGET_R] * p[TARGET_R]
    ar = p[RADIUS]
    touch2 = 4.0 * ar * ar
    pairs = n * (n - 1) / 2
    for k in range(k0, k1):
        for f in range(flags.shape[0]):
            flags[f, k] = False
        if terminate[k]:
            # Ended by the shield before the action: the state does not move, nothing collides.
            for i in range(n):
                rewards[k, i] = 0.0
            flags[F_DONE, k] = True
            flags[F_SHIELD, k] = True
            lengths[k] = steps[k]
            continue
        progress = 0.0
        out = False
        all_in = True
        for i in range(n):
            dx = target[k, 0] - pos[k, i, 0]
            dy = target[k, 1] - pos[k, i, 1]
            # Progress is measured to the circle of radius progress_radius around the target
            # centre: inside it there is nothing more to gain.
            before = max(np.sqrt(dx * dx + dy * dy) - p[PROGRESS_R], 0.0)
            ax = min(max(actions[k, i, 0], -fmax), fmax)
            ay = min(max(actions[k, i, 1], -fmax), fmax)
            vx = keep * vel[k, i, 0] + ax * gain
            vy = keep * vel[k, i, 1] + ay * gain
            speed2 = vx * vx + vy * vy
            if speed2 > vmax * vmax:
                scale = vmax / np.sqrt(speed2)
                vx *= scale
                vy *= scale
            vel[k, i, 0] = vx
            vel[k, i, 1] = vy
            x = pos[k, i, 0] + vx * dt
            y = pos[k, i, 1] + vy * dt
            pos[k, i, 0] = x
            pos[k, i, 1] = y
            dx = target[k, 0] - x
            dy = target[k, 1] - y
            after2 = dx * dx + dy * dy
            own = before - max(np.sqrt(after2) - p[PROGRESS_R], 0.0)
            progress += own
            rewards[k, i] = own  # this agent's progress, until the reward is assembled below
            if after2 > tr2:
                all_in = False
            if abs(x) > h or abs(y) > h:
                out = True
        # Real unsafety after the move: discs overlapping an obstacle (col) or each other (cross).
        col = False
        cross = False
        for i in range(n):
            x = pos[k, i, 0]
            y = pos[k, i, 1]
            for m in range(radii.shape[1]):
                dx = x - centers[k, m, 0]
                dy = y - centers[k, m, 1]
                reach = radii[k, m] + ar
                if dx * dx + dy * dy < reach * reach:
                    flags[N_FLAGS + i, k] = True
                    col = True
        flock = 0.0
        for i in range(n):
            for j in range(i + 1, n):
                dx = pos[k, j, 0] - pos[k, i, 0]
                dy = pos[k, j, 1] - pos[k, i, 1]
                d2 = dx * dx + dy * dy
                if d2 < touch2:
                    flags[N_FLAGS + n + i, k] = True
                    flags[N_FLAGS + n + j, k] = True
                    cross = True
                flock += abs(np.sqrt(d2) - p[FLOCK_DIST])
        crash = col or cross
        success = all_in and not crash and not out
        steps[k] += 1
        truncated = steps[k] >= p[MAX_STEPS] and not (success or crash or out)
        team = -p[W_FLOCK] * flock / pairs
        if success:
            team += p[W_SUCCESS]
        if p[W_SHARED] > 0.5:
            # One team reward: mean progress, and every agent pays for any crash or exit.
            reward = team + p[W_PROGRESS] * progress / n
            if crash:
                reward -= p[W_CRASH]
            if out:
                reward -= p[W_OUT]
            for i in range(n):
                rewards[k, i] = reward
        else:
            # Individual terms: an agent's own progress, and only the agents that crashed or
            # left pay for it; the flock term and the success bonus stay shared.
            for i in range(n):
                reward = team + p[W_PROGRESS] * rewards[k, i]
                if flags[N_FLAGS + i, k] or flags[N_FLAGS + n + i, k]:
                    reward -= p[W_CRASH]
                if abs(pos[k, i, 0]) > h or abs(pos[k, i, 1]) > h:
                    reward -= p[W_OUT]
                rewards[k, i] = reward
        flags[F_DONE, k] = success or crash or out or truncated
        flags[F_SUCCESS, k] = success
        flags[F_COL, k] = col
        flags[F_CROSS, k] = cross
        flags[F_OUT, k] = out
        flags[F_TRUNC, k] = truncated
        lengths[k] = steps[k]

    # For a shield termination this is the unmoved state: the observation the action came from.
    observe_range(k0, k1, pos, vel, centers, radii, target, directions, p, final_out)
    d = final_out.shape[2]
    for k in range(k0, k1):
        if flags[F_DONE, k]:
            _reset_one(k, pos, vel, centers, radii, target, steps, rng, p, directions, obs_out)
        else:
            for i in range(n):
                for c in range(d):
                    obs_out[k, i, c] = final_out[k, i, c]


@njit(cache=True, error_model="numpy")
def reset_range(k0, k1, mask, pos, vel, centers, radii, target, steps, rng, p, directions, out):
    for k in range(k0, k1):
        if mask[k]:
            reset_env(k, pos, vel, centers, radii, target, steps, rng, p)
    observe_range(k0, k1, pos, vel, centers, radii, target, directions, p, out)


@njit(cache=True, parallel=True)
def reset_parallel(mask, pos, vel, centers, radii, target, steps, rng, p, directions, out, chunk):
    """reset_range over all B environments, in chunks of `chunk` spread over numba's threads."""
    b = pos.shape[0]
    for c in prange((b + chunk - 1) // chunk):
        k0 = c * chunk
        k1 = min(k0 + chunk, b)
        reset_range(k0, k1, mask, pos, vel, centers, radii, target, steps, rng, p, directions, out)


@njit(cache=True, parallel=True)
def step_parallel(
    pos, vel, centers, radii, target, steps, rng, p, directions,
    actions, terminate, obs_out, final_out, rewards, flags, lengths, chunk,
):  # fmt: skip
    """step_range over all B environments, in chunks of `chunk` spread over numba's threads."""
    b = pos.shape[0]
    for c in prange((b + chunk - 1) // chunk):
        k0 = c * chunk
        k1 = min(k0 + chunk, b)
        step_range(
            k0, k1, pos, vel, centers, radii, target, steps, rng, p, directions,
            actions, terminate, obs_out, final_out, rewards, flags, lengths,
        )  # fmt: skip
