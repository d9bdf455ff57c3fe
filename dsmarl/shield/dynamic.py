"""The dynamic shield (paper §II.B, design §4-5): judge every agent's proposed action against the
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

from dsmarl.core.registry import backup_policies, metrics
from dsmarl.shield import builtin_verdicts
from dsmarl.shield.backup import repulsive_field, repulsive_where
from dsmarl.shield.contract import checked_backup, checked_metric
from dsmarl.shield.metrics import agent_clearance_metric, obstacle_clearance_metric
from dsmarl.shield.prior_knowledge import ShieldContext

MODES = ("terminate", "intervene", "none")

Metric = Callable[[np.ndarray, np.ndarray, ShieldContext], np.ndarray]
Backup = Callable[[np.ndarray, ShieldContext, Any], np.ndarray]


@dataclass(slots=True)
class ShieldDecision:
    """The shield's verdict on one step of B environments with n agents and C categories."""

    actions: np.ndarray  # (B, n, A) to apply (terminated environments: not to be applied)
    unsafe: np.ndarray  # (B, n, C) bool: I_m <= th_m
    terminate: np.ndarray  # (B,) bool: terminate mode and some agent unsafe
    overridden: np.ndarray  # (B, n) bool: intervene mode and the agent unsafe in some category
    # (B, n, C) the metrics I_m, only when apply(..., with_values=True) asked for them (never in
    # mode none: nothing is judged)
    values: np.ndarray | None


class DynamicShield:
    """Categories (name, metric), a backup policy and the context they read observations with."""

    def __init__(
        self,
        categories: Sequence[tuple[str, Metric]],
        backup: Backup,
        backup_spec: Any,
        context: ShieldContext,
        events: Sequence[str] | None = None,
        metric_names: Sequence[str] | None = None,
        backup_name: str | None = None,
    ) -> None:
        if not categories:
            raise ValueError("a dynamic shield needs at least one category")
        self.names = tuple(name for name, _ in categories)
        self.metric_functions = tuple(function for _, function in categories)
        # events[c]: the environment's real-unsafety signal counted for category c.
        self.events = tuple(events) if events is not None else self.names
        self.backup_function = backup
        # the registered names, for messages (a shield built from Python has its functions')
        self.metric_names = tuple(
            metric_names or (getattr(f, "__name__", "?") for f in self.metric_functions)
        )
        self.backup_name = backup_name or getattr(backup, "__name__", "?")
        self.backup_spec = backup_spec
        self.context = context
        self._fused_args = self._fused_arguments()

    def _fused_arguments(self) -> tuple[dict[str, tuple], tuple] | None:
        """The fast kernels' fixed arguments (verdicts, backup), or None if some part is user code."""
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
        directions = np.array(layout.ray_directions, dtype=np.float64)  # writable: one numba type
        n_others = layout.n_agents - 1
        low, high = float(c.action_low), float(c.action_high)
        fixed = (
            layout.rays.start,
            tuple(float(x) for x in directions[:, 0]),  # tuples: the loops unroll
            tuple(float(y) for y in directions[:, 1]),
            tuple(layout.others.start + 2 * j for j in range(n_others)),
            layout.velocity.start,
            float(c.dt), float(c.damping), float(c.sensitivity), float(c.mass),
            float(c.max_speed), low, high,
        )  # fmt: skip
        # the verdict kernel's arguments after (obs, act, th), by mode
        verdicts = {
            "terminate": (col, cross, builtin_verdicts.MODE_TERMINATE, *fixed),
            "intervene": (col, cross, builtin_verdicts.MODE_INTERVENE, *fixed),
        }
        b = self.backup_spec
        backup = (
            layout.rays.start, directions, layout.others.start, n_others,
            float(b.d_col), float(b.d_cross), float(b.gain), low, high,
        )  # fmt: skip
        return verdicts, backup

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
            metric_names=[c.metric for c in shield_spec.categories],
            backup_name=shield_spec.backup.policy,
        )

    def evaluate(self, observations: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """The metrics I_m of every (environment, agent, category): (B, n, C)."""
        obs = np.ascontiguousarray(observations, dtype=np.float64)
        act = np.ascontiguousarray(actions, dtype=np.float64)
        values = np.empty((*obs.shape[:2], len(self.names)))
        for c, function in enumerate(self.metric_functions):
            metric = self.metric_names[c]
            values[:, :, c] = checked_metric(
                function(obs, act, self.context), self.names[c], metric, c, obs.shape[:2]
            )
        return values

    def backup(self, observations: np.ndarray) -> np.ndarray:
        """The backup policy's action for every (environment, agent): (B, n, A)."""
        obs = np.ascontiguousarray(observations, dtype=np.float64)
        actions = self.backup_function(obs, self.context, self.backup_spec)
        expected = (*obs.shape[:2], self.context.action_dim)
        return checked_backup(actions, self.backup_name, expected)

    def apply(
        self,
        observations: np.ndarray,
        actions: np.ndarray,
        thresholds: np.ndarray,
        mode: str,
        *,
        with_values: bool = False,
    ) -> ShieldDecision:
        """Judge the proposals `actions` (B, n, A) at `thresholds` (C,) in `mode`.

        with_values: also return the metrics I_m in `decision.values` (the verdicts never need
        them all: the built-in kernels skip most of I_cross, see `dsmarl.shield.builtin_verdicts`).
        """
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
        dim = self.context.action_dim
        if obs.ndim != 3 or act.shape != (*obs.shape[:2], dim):
            raise ValueError(
                f"observations (B, n, D) and actions (B, n, {dim}) expected, "
                f"got {obs.shape}, {act.shape}"
            )
        if self._fused_args is None:
            decision = self._apply_general(obs, act, th, mode)  # it computes the values anyway
            if not with_values:
                decision.values = None
        else:
            decision = self._apply_fused(obs, act, th, mode)
            if with_values:
                decision.values = self.evaluate(obs, act)
        return decision

    def _apply_fused(
        self, obs: np.ndarray, act: np.ndarray, th: np.ndarray, mode: str
    ) -> ShieldDecision:
        verdicts, backup = self._fused_args  # type: ignore[misc]
        # One thread: a prange over chunks of environments ran no faster on two threads here.
        unsafe, overridden, terminate, applied, any_override = builtin_verdicts.builtin_verdicts(
            obs, act, th, *verdicts[mode]
        )
        if mode == "terminate":
            applied = act  # the proposals, unchanged (not to be applied where terminated)
        elif any_override:
            repulsive_where(obs, overridden, applied, *backup)
        return ShieldDecision(applied, unsafe, terminate, overridden, None)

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
