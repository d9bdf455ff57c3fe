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

from dsmarl.shield import fused
from dsmarl.shield.backup import repulsive_field
from dsmarl.shield.context import ShieldContext
from dsmarl.shield.metrics import agent_clearance_metric, obstacle_clearance_metric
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
        self._fused_args = self._fused_arguments()

    def _fused_arguments(self) -> tuple | None:
        """The one-pass kernel's fixed arguments, or None if some part is user code."""
        functions = self.metric_functions
        builtins = (obstacle_clearance_metric, agent_clearance_metric)
        if (
            self.backup_function is not repulsive_field
            or any(f not in builtins for f in functions)
            or len(set(functions)) != len(functions)
        ):
            return None
        col = functions.index(builtins[0]) if builtins[0] in functions else -1
        cross = functions.index(builtins[1]) if builtins[1] in functions else -1
        c, layout = self.context, self.context.layout
        return (
            col,
            cross,
            layout.rays.start,
            np.array(layout.ray_directions, dtype=np.float64),  # writable: one numba type
            layout.others.start,
            layout.n_agents - 1,
            layout.velocity.start,
            float(c.dt), float(c.damping), float(c.sensitivity), float(c.mass),
            float(c.max_speed), float(c.action_low), float(c.action_high),
            float(self.backup_spec.d_col), float(self.backup_spec.d_cross),
            float(self.backup_spec.gain),
        )  # fmt: skip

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
        count = len(self.names)
        if mode == "none":
            act = np.asarray(actions)
            batch, agents = act.shape[0], act.shape[1]
            return ShieldDecision(
                act, np.zeros((batch, agents, count), dtype=bool), np.zeros(batch, dtype=bool),
                np.zeros((batch, agents), dtype=bool), None,
            )  # fmt: skip
        if mode not in MODES:
            raise ValueError(f"unknown shield mode {mode!r}; expected one of {', '.join(MODES)}")
        th = np.ascontiguousarray(thresholds, dtype=np.float64).reshape(-1)
        if th.shape[0] != count:
            raise ValueError(
                f"{count} thresholds expected ({', '.join(self.names)}), got {th.shape[0]}"
            )
        obs = np.ascontiguousarray(observations, dtype=np.float64)
        act = np.ascontiguousarray(actions, dtype=np.float64)
        if obs.ndim != 3 or act.shape != (*obs.shape[:2], 2):
            raise ValueError(
                "observations (B, n, D) and actions (B, n, 2) expected, "
                f"got {obs.shape}, {act.shape}"
            )
        if self._fused_args is not None:
            return self._apply_fused(obs, act, th, mode)
        return self._apply_general(obs, act, th, mode)

    def _apply_fused(
        self, obs: np.ndarray, act: np.ndarray, th: np.ndarray, mode: str
    ) -> ShieldDecision:
        col, cross, *fixed = self._fused_args  # type: ignore[misc]
        code = fused.MODE_TERMINATE if mode == "terminate" else fused.MODE_INTERVENE
        values, unsafe, overridden, terminate, applied = fused.builtin_shield(
            obs, act, col, cross, th, code, *fixed
        )
        if mode == "terminate":
            applied = act  # the proposals, unchanged (not to be applied where terminated)
        return ShieldDecision(applied, unsafe, terminate, overridden, values)

    def _apply_general(
        self, obs: np.ndarray, act: np.ndarray, th: np.ndarray, mode: str
    ) -> ShieldDecision:
        """Any registered metrics and backup: one vectorized call each."""
        batch, agents = act.shape[0], act.shape[1]
        values = self.evaluate(obs, act)
        unsafe = values <= th  # the paper's "I_m <= th_m is unsafe by threshold"
        agent_unsafe = unsafe.any(axis=2)
        if mode == "terminate":
            return ShieldDecision(
                act, unsafe, agent_unsafe.any(axis=1), np.zeros((batch, agents), dtype=bool),
                values,
            )  # fmt: skip
        no_termination = np.zeros(batch, dtype=bool)
        if not agent_unsafe.any():  # the backup is evaluated only when some agent needs it
            return ShieldDecision(act, unsafe, no_termination, agent_unsafe, values)
        applied = np.where(agent_unsafe[:, :, None], self.backup(obs), act)
        return ShieldDecision(applied, unsafe, no_termination, agent_unsafe, values)
