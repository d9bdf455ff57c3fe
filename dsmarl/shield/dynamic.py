"""The dynamic shield (paper §II.B, DESIGN §4): judge every agent's proposed action against the
current thresholds and terminate or intervene.

    terminate  an environment in which any agent's action is unsafe by threshold (I_m <= th_m
               for some category m) must end *before* the actions are applied; the returned
               actions are the proposals unchanged and must not be applied there.
    intervene  each agent whose action is unsafe by threshold applies the backup policy's
               action instead; every other agent applies its own proposal.
    none       no shield: the proposals pass through and nothing is judged (no metric is
               computed, so this mode costs nothing; call `evaluate` to log metrics anyway).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dsmarl.shield.context import ShieldContext
from dsmarl.spec.registry import backup_policies, metrics

MODES = ("terminate", "intervene", "none")

Metric = Callable[[np.ndarray, np.ndarray, ShieldContext], np.ndarray]
Backup = Callable[[np.ndarray, ShieldContext, Any], np.ndarray]


@dataclass(frozen=True)
class ShieldDecision:
    """The shield's verdict on one step of B environments with n agents and C categories."""

    actions: np.ndarray  # (B, n, 2) to apply (terminated environments: not to be applied)
    unsafe: np.ndarray  # (B, n, C) bool: I_m <= th_m
    terminate: np.ndarray  # (B,) bool: terminate mode and some agent unsafe
    overridden: np.ndarray  # (B, n) bool: intervene mode and the agent unsafe in some category
    values: np.ndarray | None  # (B, n, C) the metrics I_m (None in mode none)
    backup_actions: np.ndarray | None  # (B, n, 2) when the backup was evaluated, else None


class DynamicShield:
    """Categories (name, metric), a backup policy and the context they read observations with."""

    def __init__(
        self,
        categories: Sequence[tuple[str, Metric]],
        backup: Backup,
        backup_spec: Any,
        context: ShieldContext,
        events: Sequence[str] | None = None,
    ) -> None:
        if not categories:
            raise ValueError("a dynamic shield needs at least one category")
        self.names = tuple(name for name, _ in categories)
        self.metric_functions = tuple(function for _, function in categories)
        # events[c]: the environment's real-unsafety signal counted for category c.
        self.events = tuple(events) if events is not None else self.names
        self.backup_function = backup
        self.backup_spec = backup_spec
        self.context = context

    @classmethod
    def from_spec(cls, shield_spec: Any, env_spec: Any) -> DynamicShield:
        """Look the spec's metric and backup names up in the registries."""
        categories = [(c.name, metrics.get(c.metric)) for c in shield_spec.categories]
        return cls(
            categories,
            backup_policies.get(shield_spec.backup.policy),
            shield_spec.backup,
            ShieldContext.from_env_spec(env_spec),
            events=[c.event or c.name for c in shield_spec.categories],
        )

    def evaluate(self, observations: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """The metrics I_m of every (environment, agent, category): (B, n, C)."""
        obs = np.ascontiguousarray(observations, dtype=np.float64)
        act = np.ascontiguousarray(actions, dtype=np.float64)
        values = np.empty((*obs.shape[:2], len(self.names)))
        for c, function in enumerate(self.metric_functions):
            values[:, :, c] = function(obs, act, self.context)
        return values

    def backup(self, observations: np.ndarray) -> np.ndarray:
        """The backup policy's action for every (environment, agent): (B, n, 2)."""
        obs = np.ascontiguousarray(observations, dtype=np.float64)
        return self.backup_function(obs, self.context, self.backup_spec)

    def apply(
        self, observations: np.ndarray, actions: np.ndarray, thresholds: np.ndarray, mode: str
    ) -> ShieldDecision:
        """Judge the proposals `actions` (B, n, 2) at `thresholds` (C,) in `mode`."""
        obs = np.ascontiguousarray(observations, dtype=np.float64)
        act = np.ascontiguousarray(actions, dtype=np.float64)
        batch, agents = act.shape[0], act.shape[1]
        count = len(self.names)
        if mode == "none":
            no = np.zeros((batch, agents), dtype=bool)
            return ShieldDecision(
                act, np.zeros((batch, agents, count), dtype=bool), np.zeros(batch, dtype=bool),
                no, None, None,
            )  # fmt: skip
        if mode not in MODES:
            raise ValueError(f"unknown shield mode {mode!r}; expected one of {', '.join(MODES)}")
        th = np.asarray(thresholds, dtype=np.float64).reshape(-1)
        if th.shape[0] != count:
            raise ValueError(
                f"{count} thresholds expected ({', '.join(self.names)}), got {th.shape[0]}"
            )
        values = self.evaluate(obs, act)
        unsafe = values <= th  # the paper's "I_m <= th_m is unsafe by threshold"
        agent_unsafe = unsafe.any(axis=2)
        if mode == "terminate":
            return ShieldDecision(
                act, unsafe, agent_unsafe.any(axis=1), np.zeros((batch, agents), dtype=bool),
                values, None,
            )  # fmt: skip
        # intervene: the backup is evaluated only when some agent needs it.
        if not agent_unsafe.any():
            return ShieldDecision(
                act, unsafe, np.zeros(batch, dtype=bool), agent_unsafe, values, None
            )
        backup = self.backup(obs)
        applied = np.where(agent_unsafe[:, :, None], backup, act)
        return ShieldDecision(
            applied, unsafe, np.zeros(batch, dtype=bool), agent_unsafe, values, backup
        )
