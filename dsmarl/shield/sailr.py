"""SAILR's intervention rule (Wagener, Boots and Cheng, "Safe Reinforcement Learning Using
Advantage-Based Intervention", ICML 2021; design §7).

The backup policy's cost critic Q_c (learned by the training code from replay, cost 1 on a real
unsafety) scores the learner's proposal against the backup's own action; SAILR intervenes where
the proposal's cost advantage is too large:

    intervene  <=>  Q_c(o_i, a_i) - Q_c(o_i, backup(o_i)) > eta

On intervention the backup action is applied and the learner sees an absorbing transition with a
penalty (the training loop's job).
"""

from __future__ import annotations

import numpy as np

__all__ = ["sailr_actions", "sailr_intervene"]


def sailr_intervene(q_action: np.ndarray, q_backup: np.ndarray, eta: float) -> np.ndarray:
    """Bool array, broadcast of the inputs: True where Q_c(o, a) - Q_c(o, backup(o)) > eta."""
    if eta < 0:
        raise ValueError(f"eta ({eta}) must be >= 0")
    advantage = np.asarray(q_action, dtype=np.float64) - np.asarray(q_backup, dtype=np.float64)
    # Strict: an advantage exactly eta is tolerated, as in the paper's definition.
    return advantage > eta


def sailr_actions(
    proposed: np.ndarray, backup_actions: np.ndarray, intervene: np.ndarray
) -> np.ndarray:
    """Applied actions (B, n, 2): the backup's where `intervene` (B, n), the proposal elsewhere."""
    mask = np.asarray(intervene, dtype=bool)[..., None]
    return np.where(mask, backup_actions, proposed)
