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
from dsmarl.shield.metrics import agent_clearance_kernel, obstacle_clearance_kernel, row_move

KIND_OBSTACLE = 0
KIND_AGENT = 1
MODE_TERMINATE = 0
MODE_INTERVENE = 1


@numba.njit(cache=True, error_model="numpy")
def builtin_shield(
    rows, actions, kinds, thresholds, mode,
    ray_start, directions, others_start, n_others, vel,
    dt, damping, sensitivity, mass, max_speed, low, high,
    d_col, d_cross, gain,
    values, unsafe, overridden, terminate, applied,
):  # fmt: skip
    """rows (B*n, D), actions (B*n, 2); fills values (B*n, C), unsafe (B*n, C), overridden
    (B*n,), terminate (B,) and applied (B*n, 2)."""
    agents = rows.shape[0] // terminate.shape[0]
    categories = kinds.shape[0]
    for b in range(terminate.shape[0]):
        any_unsafe = False
        for r in range(b * agents, (b + 1) * agents):
            mx, my = row_move(
                rows, actions, r, vel, dt, damping, sensitivity, mass, max_speed, low, high
            )
            agent_unsafe = False
            for c in range(categories):
                if kinds[c] == KIND_OBSTACLE:
                    value = obstacle_clearance_kernel(rows, r, ray_start, directions, mx, my)
                else:
                    value = agent_clearance_kernel(rows, r, others_start, n_others, mx, my)
                values[r, c] = value
                flag = value <= thresholds[c]
                unsafe[r, c] = flag
                agent_unsafe = agent_unsafe or flag
            any_unsafe = any_unsafe or agent_unsafe
            if mode == MODE_INTERVENE and agent_unsafe:
                ax, ay = repulsive_action_kernel(
                    rows, ray_start, directions, rows, others_start, n_others, r,
                    d_col, d_cross, gain, low, high,
                )  # fmt: skip
                applied[r, 0] = ax
                applied[r, 1] = ay
                overridden[r] = True
            else:
                applied[r, 0] = actions[r, 0]
                applied[r, 1] = actions[r, 1]
                overridden[r] = False
        terminate[b] = mode == MODE_TERMINATE and any_unsafe
