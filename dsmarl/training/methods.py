"""The methods of Table I, one object each: what a method does to the policy's proposals before
they reach the environment, and what its replay buffer stores (design §5).

    method = build_method(spec)            # the one place that reads shield.kind
    learner = build_learner(spec, env, method)
    method.bind(learner)                   # SAILR's filter reads the learner's cost critic
    filtered = method.filter(observations, proposed, mode, thresholds)
    buffer.add(**method.transition(observations, proposed, filtered, result, mode))

Plain MADDPG / MATD3 pass proposals through. DS-MARL filters them with the dynamic shield in
the phase's mode (terminate: the episode ends before an unsafe action; intervene: the backup
replaces each unsafe agent's action) and updates its thresholds by Eq. (1). SAILR replaces an
agent's action by the backup's when its cost advantage over the backup exceeds eta.  A new method,
or a new choice of what a method stores, is one subclass here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from dsmarl.envs.flocking import VecFlockingEnv
from dsmarl.learners import MATD3, learner_class, sailr_fields
from dsmarl.shield import DynamicShield, ThresholdController, sailr_intervene
from dsmarl.spec import ExperimentSpec, SailrSpec
from dsmarl.spec.shield import KNOWN_EVENTS


@dataclass(frozen=True)
class Filtered:
    applied: np.ndarray  # (B, n, 2) actions the environment applies
    terminate: np.ndarray | None  # (B,) environments the shield ends before acting, or None
    overridden: np.ndarray  # (B, n) agents whose action was replaced by the backup


class PlainMethod:
    """MADDPG / MATD3 without a shield: proposals are applied, the buffer stores what happened."""

    kind: ClassVar[str] = "none"
    shielded: ClassVar[bool] = False  # has an execution-time shield
    dynamic: ClassVar[bool] = False  # has thresholds updated by Eq. (1)

    def __init__(self, spec: ExperimentSpec) -> None:
        self.spec = spec

    # -- what the method adds to the learner and the buffer -----------------------------------
    def cost_critic(self) -> SailrSpec | None:
        """The cost critic the learner must train, or None."""
        return None

    def replay_fields(self, n_agents: int) -> dict[str, tuple[tuple[int, ...], np.dtype]] | None:
        """Replay-buffer fields beyond (o, a, r, o', terminal)."""
        return None

    def bind(self, learner: MATD3) -> None:
        """Called once the learner exists."""

    def threshold_controller(self) -> ThresholdController | None:
        return None

    # -- every step -------------------------------------------------------------------------
    def filter(
        self, observations: np.ndarray, proposed: np.ndarray, mode: str, thresholds: np.ndarray
    ) -> Filtered:
        batch, agents = proposed.shape[:2]
        return Filtered(proposed, None, np.zeros((batch, agents), dtype=bool))

    __call__ = filter  # evaluate() takes any filter as a callable

    def transition(self, observations, proposed, filtered: Filtered, result, mode: str) -> dict:
        """The fields the replay buffer stores for this step."""
        return {
            "obs": observations,
            "actions": filtered.applied,
            "rewards": result.rewards.astype(np.float32),
            "next_obs": result.final_observations,
            "terminal": result.done & ~result.truncated,  # a time limit bootstraps
        }

    def without_shield(self) -> PlainMethod:
        """The same policy evaluated with no shield at all."""
        return PlainMethod(self.spec)


class DynamicShieldMethod(PlainMethod):
    """DS-MARL (paper §II.B): the dynamic shield, in the phase's mode, at thresholds from Eq. (1)."""

    kind = "dynamic"
    shielded = True
    dynamic = True

    def __init__(self, spec: ExperimentSpec) -> None:
        super().__init__(spec)
        self.shield = DynamicShield.from_spec(spec.shield, spec.env)
        self.stores_proposal = spec.shield.intervene_stores == "proposed"

    def replay_fields(self, n_agents: int):
        if self.stores_proposal:
            return {"intervened": ((n_agents,), np.dtype(np.bool_))}
        return None

    def threshold_controller(self) -> ThresholdController:
        return ThresholdController.from_spec(self.spec.shield)

    def filter(self, observations, proposed, mode, thresholds) -> Filtered:
        if mode == "none":
            return super().filter(observations, proposed, mode, thresholds)
        decision = self.shield.apply(observations, proposed, thresholds, mode)
        terminate = decision.terminate if mode == "terminate" else None
        return Filtered(decision.actions, terminate, decision.overridden)

    __call__ = filter

    def transition(self, observations, proposed, filtered, result, mode) -> dict:
        fields = super().transition(observations, proposed, filtered, result, mode)
        if filtered.terminate is not None:
            # Terminate mode: the proposal was judged unsafe and never applied; the learner
            # sees it end the episode, with the termination penalty.
            fields["rewards"][result.shield_terminated] = -self.spec.shield.termination_penalty
            fields["actions"] = proposed
        if not self.stores_proposal:
            return fields
        if mode == "intervene":
            # intervene_stores 'proposed': an overridden agent's learner sees its own proposal
            # end in an absorbing state with the crash penalty; the episode goes on.
            fields["rewards"][filtered.overridden] = -self.spec.env.reward.crash
            fields["actions"] = proposed
            fields["intervened"] = filtered.overridden
        else:
            fields["intervened"] = np.zeros_like(filtered.overridden)
        return fields


class SailrMethod(PlainMethod):
    """SAILR (Wagener et al. 2021): intervene when Q_c(o, a) - Q_c(o, backup(o)) > eta."""

    kind = "sailr"
    shielded = True

    def __init__(self, spec: ExperimentSpec) -> None:
        super().__init__(spec)
        self.shield = DynamicShield.from_spec(spec.shield, spec.env)  # for its backup policy
        self.sailr = spec.shield.sailr
        self.learner: MATD3 | None = None

    def cost_critic(self) -> SailrSpec:
        return self.sailr

    def replay_fields(self, n_agents: int):
        return sailr_fields(n_agents)

    def bind(self, learner: MATD3) -> None:
        self.learner = learner

    def filter(self, observations, proposed, mode, thresholds) -> Filtered:
        if mode == "none":
            return super().filter(observations, proposed, mode, thresholds)
        if self.learner is None:
            raise RuntimeError("SAILR's filter needs the learner's cost critic: call bind() first")
        backup = self.shield.backup(observations)
        q_proposed = self.learner.cost_values(observations, proposed)
        q_backup = self.learner.cost_values(observations, backup)
        intervene = sailr_intervene(q_proposed, q_backup, self.sailr.eta)
        applied = np.where(intervene[:, :, None], backup, proposed)
        return Filtered(applied, None, intervene)

    __call__ = filter

    def transition(self, observations, proposed, filtered, result, mode) -> dict:
        fields = super().transition(observations, proposed, filtered, result, mode)
        # The learner sees an intervened agent's proposal end in an absorbing state with the
        # intervention penalty; the cost critic learns the backup's cost from real crashes.
        fields["rewards"][filtered.overridden] = -self.sailr.intervention_penalty
        fields["actions"] = proposed
        fields["intervened"] = filtered.overridden
        crashed = np.logical_or.reduce([getattr(result, f"agent_unsafe_{e}") for e in KNOWN_EVENTS])
        fields["cost"] = crashed.astype(np.float32)
        fields["next_backup_actions"] = self.shield.backup(result.final_observations)
        fields["applied_actions"] = filtered.applied
        return fields


METHODS: dict[str, type[PlainMethod]] = {
    "none": PlainMethod,
    "dynamic": DynamicShieldMethod,
    "sailr": SailrMethod,
}


def method_class(spec: ExperimentSpec) -> type[PlainMethod]:
    """The class of the spec's method (its flags, without building its shield)."""
    return METHODS[spec.shield.kind]


def build_method(spec: ExperimentSpec) -> PlainMethod:
    return method_class(spec)(spec)


def build_learner(spec: ExperimentSpec, env: VecFlockingEnv, method: PlainMethod) -> MATD3:
    """MADDPG or MATD3 (spec.learner's settings), with the cost critic the method needs."""
    return learner_class(spec.learner)(
        spec.learner, env.n_agents, env.obs_dim, action_dim=2,
        action_low=env.action_low, action_high=env.action_high, seed=spec.seed,
        sailr=method.cost_critic(),
    )  # fmt: skip


__all__: list[Any] = [
    "METHODS",
    "DynamicShieldMethod",
    "Filtered",
    "PlainMethod",
    "SailrMethod",
    "build_learner",
    "build_method",
    "method_class",
]
