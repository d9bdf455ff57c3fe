"""One-pass kernel for the built-in shield (I_col, I_cross and the repulsive backup).

`DynamicShield` uses it when every category's metric and the backup policy are the built-ins:
the displacement is computed once per agent for all categories, and the backup action only for
the agents it overrides.  It is built from the same per-element helpers as the registered
functions, so its results are bitwise those of the general path (tests check this);
user-registered metrics or backups take the general path.
"""

from __future__ import annotations

import numba
import numpy as np

from dsmarl.shield.backup import repulsive_action_kernel
from dsmarl.shield.metrics import agent_term, ray_term, row_move

MODE_TERMINATE = 0
MODE_INTERVENE = 1


@numba.njit(cache=True, error_model="numpy")
def builtin_shield(
    observations, proposed, col_index, cross_index, thresholds, mode,
    ray_start, directions, others_start, n_others, vel,
    dt, damping, sensitivity, mass, max_speed, low, high,
    d_col, d_cross, gain,
):  # fmt: skip
    """observations (B, n, D), proposed (B, n, 2), C-contiguous float64 ->
    values (B, n, C), unsafe (B, n, C), overridden (B, n), terminate (B,), applied (B, n, 2).
    col_index / cross_index: the column of I_col / I_cross among the categories, or -1 when the
    shield does not use that metric.  (Outputs are allocated here: it saves Python overhead.)

    Loops run over agents innermost, one ray or neighbour at a time, so that LLVM vectorizes
    them (1.7x faster than agent-by-agent); each element is the same expression, in the same
    order, as in the per-agent kernels, so the results are bitwise theirs.
    """
    batch, agents = observations.shape[0], observations.shape[1]
    count = batch * agents
    categories = thresholds.shape[0]
    rows = observations.reshape(count, observations.shape[2])
    actions = proposed.reshape(count, 2)
    values = np.empty((count, categories))
    unsafe = np.empty((count, categories), dtype=np.bool_)
    overridden = np.empty(count, dtype=np.bool_)
    terminate = np.empty(batch, dtype=np.bool_)
    applied = np.empty((count, 2))
    mx = np.empty(count)
    my = np.empty(count)
    for r in range(count):
        mx[r], my[r] = row_move(
            rows, actions, r, vel, dt, damping, sensitivity, mass, max_speed, low, high
        )
    col = np.full(count, np.inf) if col_index >= 0 else np.empty(0)
    if col_index >= 0:
        for k in range(directions.shape[0]):
            ux = directions[k, 0]
            uy = directions[k, 1]
            for r in range(count):
                col[r] = min(col[r], ray_term(rows[r, ray_start + k], ux, uy, mx[r], my[r]))
    cross = np.full(count, np.inf) if cross_index >= 0 else np.empty(0)
    if cross_index >= 0:
        for j in range(n_others):
            x = others_start + 2 * j
            for r in range(count):
                cross[r] = min(cross[r], agent_term(rows[r, x], rows[r, x + 1], mx[r], my[r]))
    # Verdicts. Bitwise | and & rather than `or` / `and`: no data-dependent branches.
    intervene = mode == MODE_INTERVENE
    flagged = np.zeros(count, dtype=np.bool_)
    if col_index >= 0:
        th_col = thresholds[col_index]
        for r in range(count):
            values[r, col_index] = col[r]
            flag = col[r] <= th_col
            unsafe[r, col_index] = flag
            flagged[r] = flag
    if cross_index >= 0:
        th_cross = thresholds[cross_index]
        for r in range(count):
            values[r, cross_index] = cross[r]
            flag = cross[r] <= th_cross
            unsafe[r, cross_index] = flag
            flagged[r] = flagged[r] | flag
    any_override = False
    for r in range(count):
        overridden[r] = flagged[r] & intervene
        any_override = any_override | overridden[r]
        applied[r, 0] = actions[r, 0]
        applied[r, 1] = actions[r, 1]
    terminate_mode = mode == MODE_TERMINATE
    for b in range(batch):
        any_unsafe = False
        for r in range(b * agents, (b + 1) * agents):
            any_unsafe = any_unsafe | flagged[r]
        terminate[b] = any_unsafe & terminate_mode
    # The backup, only for the agents it overrides.
    if any_override:
        for r in range(count):
            if overridden[r]:
                ax, ay = repulsive_action_kernel(
                    rows, ray_start, directions, rows, others_start, n_others, r,
                    d_col, d_cross, gain, low, high,
                )  # fmt: skip
                applied[r, 0] = ax
                applied[r, 1] = ay
    return (
        values.reshape(batch, agents, categories),
        unsafe.reshape(batch, agents, categories),
        overridden.reshape(batch, agents),
        terminate,
        applied.reshape(batch, agents, 2),
    )
