"""How each method filters its policy's proposals before they reach the environment.

DS-MARL: the dynamic shield in the phase's mode (terminate: end the episode; intervene: the backup
policy replaces each unsafe agent's action).  SAILR: the backup replaces an agent's action when
its cost advantage over the backup exceeds eta.  Plain MADDPG / MATD3: nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dsmarl.shield import DynamicShield, sailr_intervene


@dataclass(frozen=True)
class Filtered:
    applied: np.ndarray  # (B, n, 2) actions the environment applies
    terminate: np.ndarray | None  # (B,) environments the shield ends before acting, or None
    overridden: np.ndarray  # (B, n) agents whose action was replaced by the backup


class ActionFilter:
    """One method's execution-time shield: `kind` dynamic, sailr or none."""

    def __init__(self, kind: str, shield: DynamicShield | None, learner=None, eta: float = 0.0):
        if kind != "none" and shield is None:
            raise ValueError(f"a {kind} filter needs the shield's backup policy")
        self.kind = kind
        self.shield = shield
        self.learner = learner  # SAILR reads its cost critic
        self.eta = eta

    def backup(self, observations: np.ndarray) -> np.ndarray:
        return self.shield.backup(observations)

    def __call__(
        self, observations: np.ndarray, proposed: np.ndarray, mode: str, thresholds: np.ndarray
    ) -> Filtered:
        batch, agents = proposed.shape[:2]
        if self.kind == "none" or mode == "none":
            return Filtered(proposed, None, np.zeros((batch, agents), dtype=bool))
        if self.kind == "sailr":
            backup = self.shield.backup(observations)
            q_proposed = self.learner.cost_values(observations, proposed)
            q_backup = self.learner.cost_values(observations, backup)
            intervene = sailr_intervene(q_proposed, q_backup, self.eta)
            applied = np.where(intervene[:, :, None], backup, proposed)
            return Filtered(applied, None, intervene)
        decision = self.shield.apply(observations, proposed, thresholds, mode)
        terminate = decision.terminate if mode == "terminate" else None
        return Filtered(decision.actions, terminate, decision.overridden)
