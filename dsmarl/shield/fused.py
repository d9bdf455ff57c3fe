"""One-pass kernel for the built-in shield (I_col, I_cross and the repulsive backup).

`DynamicShield` uses it when every category's metric and the backup policy are the built-ins:
the displacement is computed once per agent for all categories, the thresholds are compared in
the same loop, and the backup action is computed only for the agents it overrides.  It calls
the very kernels the registered functions call, so its results are bitwise those of the general
path (tests check this); user-registered metrics or backups take the general path.
"""

from __future__ import annotations

import numba

from dsmarl.shield.backup import repulsive_action_kernel
from dsmarl.shield.metrics import (
    _batch_move,
    agent_clearance_kernel,
    obstacle_clearance_kernel,
)

KIND_OBSTACLE = 0
KIND_AGENT = 1
MODE_TERMINATE = 0
MODE_INTERVENE = 1


@numba.njit(cache=True, error_model="numpy")
def builtin_shield(
    obs, actions, kinds, thresholds, mode,
    ray_start, directions, others_start, n_others, vel,
    dt, damping, sensitivity, mass, max_speed, low, high,
    d_col, d_cross, gain,
    values, unsafe, overridden, terminate, applied,
):  # fmt: skip
    """Fill values (B,n,C), unsafe (B,n,C), overridden (B,n), terminate (B,), applied (B,n,2)."""
    batch, agents = obs.shape[0], obs.shape[1]
    n_rays = directions.shape[0]
    categories = kinds.shape[0]
    for b in range(batch):
        any_unsafe = False
        for i in range(agents):
            mx, my = _batch_move(
                obs, actions, b, i, vel, dt, damping, sensitivity, mass, max_speed, low, high
            )
            agent_unsafe = False
            for c in range(categories):
                if kinds[c] == KIND_OBSTACLE:
                    value = obstacle_clearance_kernel(
                        obs[b, i, ray_start : ray_start + n_rays], directions, mx, my
                    )
                else:
                    value = agent_clearance_kernel(obs[b, i], others_start, n_others, mx, my)
                values[b, i, c] = value
                flag = value <= thresholds[c]
                unsafe[b, i, c] = flag
                agent_unsafe = agent_unsafe or flag
            any_unsafe = any_unsafe or agent_unsafe
            if mode == MODE_INTERVENE and agent_unsafe:
                ax, ay = repulsive_action_kernel(
                    obs[b, i, ray_start : ray_start + n_rays], directions, obs[b, i],
                    others_start, n_others, d_col, d_cross, gain, low, high,
                )  # fmt: skip
                applied[b, i, 0] = ax
                applied[b, i, 1] = ay
                overridden[b, i] = True
            else:
                applied[b, i, 0] = actions[b, i, 0]
                applied[b, i, 1] = actions[b, i, 1]
                overridden[b, i] = False
        terminate[b] = mode == MODE_TERMINATE and any_unsafe
