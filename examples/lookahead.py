"""A user-defined safety metric, registered by name so a spec can use it (see README, "Your own
categories").  Listed under the spec's `plugins:`, this module is imported before validation.

I_lookahead(o_i, a_i) = min_k (d_obs_k - H * dot(u_k, move)): the paper's I_col, but extending
the one-step displacement H steps ahead, so fast approaches are judged unsafe earlier.
"""

import numpy as np

from dsmarl.spec import register_metric

HORIZON = 3


# Measured from the agent's centre to an obstacle's edge: contact at one agent radius.
@register_metric("obstacle_lookahead", contact=lambda task: task.agent_radius)
def obstacle_lookahead(observations: np.ndarray, actions: np.ndarray, context) -> np.ndarray:
    """(B, n, D) observations and (B, n, 2) actions -> (B, n) metric, vectorized with numpy."""
    layout = context.layout
    force = np.clip(actions, context.action_low, context.action_high)
    velocity = observations[..., layout.velocity]
    # The agent's own motion model (the paper's "simple prior knowledge"), as the env applies it.
    new_velocity = (
        1 - context.damping
    ) * velocity + force * context.sensitivity / context.mass * context.dt
    speed = np.linalg.norm(new_velocity, axis=-1, keepdims=True)
    new_velocity *= np.minimum(1.0, context.max_speed / np.maximum(speed, 1e-12))
    move = new_velocity * context.dt  # (B, n, 2)
    rays = observations[..., layout.rays]  # (B, n, K)
    along = move @ layout.ray_directions.T  # (B, n, K): dot(u_k, move)
    return (rays - HORIZON * along).min(axis=-1)
