"""Fast kernels for the built-in shield (I_col, I_cross and the repulsive backup).

`DynamicShield` uses them when every category's metric and the backup policy are the built-ins;
user-registered metrics or backups take the general path.  The verdicts (`unsafe`, `overridden`,
`terminate`) and the applied actions are exactly those of the general path, which computes every
I_m and compares it with th_m (tests check this bit for bit); what is saved:

- a step moves an agent at most max_speed * dt, so rays reading more than th_col + that, and
  neighbours farther than th_cross + that, cannot be unsafe and need no term at all; an agent
  with none nearer needs not even its displacement (which costs a sqrt and a division);
- the displacement, where needed, is computed once for all categories;
- the ray and neighbour counts are compile-time constants (tuples), so the per-agent loops unroll;
- for nearer neighbours I_cross <= th_cross is decided without a square root or a division when
  it is clear by a margin (`_certainly_clear`); only the others get the exact term;
- the backup (`backup.repulsive_where`) runs in a kernel of its own, for the agents it
  overrides only.

The metric values themselves are not computed here: `DynamicShield.apply(..., with_values=True)`
computes them with the general kernels.
"""

from __future__ import annotations

import numba
import numpy as np

from dsmarl.shield.metrics import agent_term, ray_term, row_move

MODE_TERMINATE = 0
MODE_INTERVENE = 1

# Relative margin of `_certainly_clear`, far above the ~1e-15 rounding of either formula.
_MARGIN = 1e-9


@numba.njit(cache=True, inline="always", error_model="numpy")
def _certainly_clear(rx, ry, mx, my, th, th2):
    """True only if agent_term(rx, ry, mx, my) > th for certain (False: compute it exactly).

    With s = |r|^2 > 0, d = sqrt(s) and p = dot(r, move), agent_term is d - p/d, so
    term > th  <=>  q = s - p > th * d.  The test asks q - m > th * d with a margin
    m = 1e-9 (s + |p|), in squares when both sides are positive (th >= 0) and by signs
    otherwise; m dwarfs the rounding of q, of the squares and of agent_term itself (a few
    1e-16 (s + |p|)), so a True here never disagrees with the exact term.  th2 = th * th.
    """
    s = rx * rx + ry * ry
    p = rx * mx + ry * my
    hi = (s - p) - _MARGIN * (s + abs(p))
    positive = (hi > 0.0) & (hi * hi > th2 * s)  # th >= 0: both sides >= 0, compare squares
    negative = (hi >= 0.0) | (th2 * s > hi * hi)  # th < 0: th * d < 0
    clear = positive if th >= 0.0 else negative
    return clear & (s > 0.0)  # s = 0 (coincident agents) or NaN: decide exactly


@numba.njit(cache=True, error_model="numpy")
def builtin_verdicts(
    observations, proposed, thresholds, col_index, cross_index, mode,
    ray_start, ray_x, ray_y, other_columns, vel,
    dt, damping, sensitivity, mass, max_speed, low, high,
):  # fmt: skip
    """observations (B, n, D), proposed (B, n, 2), C-contiguous float64 ->
    unsafe (B, n, C), overridden (B, n), terminate (B,), applied (B, n, 2), any_override.

    col_index / cross_index: the column of I_col / I_cross among the categories, or -1 when the
    shield does not use that metric.  ray_x, ray_y: the ray directions' components (K-tuples);
    other_columns: the column of each neighbour's relative x (J-tuple).  `applied` holds the
    proposals; `backup.repulsive_where` then overwrites the overridden agents' rows.
    """
    batch, agents, categories = observations.shape[0], observations.shape[1], thresholds.shape[0]
    rows = observations.reshape(batch * agents, observations.shape[2])
    actions = proposed.reshape(batch * agents, 2)
    unsafe = np.zeros((batch * agents, categories), dtype=np.bool_)
    overridden = np.empty(batch * agents, dtype=np.bool_)
    terminate = np.empty(batch, dtype=np.bool_)
    applied = np.empty((batch * agents, 2))
    th_col = thresholds[col_index] if col_index >= 0 else 0.0
    th_cross = thresholds[cross_index] if cross_index >= 0 else 0.0
    th2_cross = th_cross * th_cross
    # A step moves at most max_speed * dt, so a ray reading or a neighbour farther than
    # th + max_speed * dt (plus a margin far above rounding) cannot be unsafe: no term needed.
    step = max_speed * dt
    reach_col = th_col + step + _MARGIN * (abs(th_col) + step)
    reach_cross = th_cross + step + _MARGIN * (abs(th_cross) + step)
    far2_cross = reach_cross * reach_cross if reach_cross > 0.0 else np.inf
    intervene = mode == MODE_INTERVENE
    terminate_mode = mode == MODE_TERMINATE
    any_override = False
    for b in range(batch):
        any_unsafe = False
        for r in range(b * agents, (b + 1) * agents):
            # Which rays and neighbours could a step bring within the threshold? Usually none.
            # (Written out here: moved into a helper function, this loop ran 2x slower.)
            rays_near = False
            if col_index >= 0:
                nearest = np.inf
                for k in range(len(ray_x)):
                    nearest = min(nearest, rows[r, ray_start + k])
                rays_near = not nearest > reach_col  # `not >`: NaN is judged exactly
            others_near = False
            if cross_index >= 0:
                for j in range(len(other_columns)):
                    rx = rows[r, other_columns[j]]
                    ry = rows[r, other_columns[j] + 1]
                    others_near = others_near | (not rx * rx + ry * ry > far2_cross)
            col_unsafe = False
            cross_unsafe = False
            if rays_near | others_near:
                # Only now the displacement: its square root and division are the costly part.
                mx, my = row_move(
                    rows, actions, r, vel, dt, damping, sensitivity, mass, max_speed, low, high
                )
                if rays_near:
                    col = np.inf
                    for k in range(len(ray_x)):
                        term = ray_term(rows[r, ray_start + k], ray_x[k], ray_y[k], mx, my)
                        col = min(col, term)
                    col_unsafe = col <= th_col
                if others_near:
                    for j in range(len(other_columns)):
                        rx = rows[r, other_columns[j]]
                        ry = rows[r, other_columns[j] + 1]
                        if rx * rx + ry * ry > far2_cross:
                            continue
                        if not _certainly_clear(rx, ry, mx, my, th_cross, th2_cross):
                            term = agent_term(rx, ry, mx, my)
                            cross_unsafe = cross_unsafe | (term <= th_cross)
            if col_index >= 0:
                unsafe[r, col_index] = col_unsafe
            if cross_index >= 0:
                unsafe[r, cross_index] = cross_unsafe
            flag = col_unsafe | cross_unsafe
            any_unsafe = any_unsafe | flag
            overridden[r] = flag & intervene
            any_override = any_override | overridden[r]
            applied[r, 0] = actions[r, 0]
            applied[r, 1] = actions[r, 1]
        terminate[b] = any_unsafe & terminate_mode
    return (
        unsafe.reshape(batch, agents, categories),
        overridden.reshape(batch, agents),
        terminate,
        applied.reshape(batch, agents, 2),
        any_override,
    )
