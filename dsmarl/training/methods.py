"""The methods of Table I, one object each: what a method does to the policy's proposals before
they reach the environment, and what its replay buffer stores (design §5).

    method = build_method(spec)            # the one place that reads shield.kind
    learner = build_learner(spec, env, method)
    method.bind(learner)                   # SAILR's filter reads the learner's cost critic
    filtered = method.filter(observations, proposed, mode, thresholds)
    result = env.step(filtered.applied, terminate=filtered.terminate)
    method.observe_done(result.done)       # per-episode state (SAILR's backup latch)
    for fields in method.transitions(observations, proposed, filtered, result, mode):
        buffer.add(**fields)

Plain MADDPG / MATD3 pass proposals through. DS-MARL filters them with the dynamic shield in
the phase's mode (terminate: the episode ends before an unsafe action; intervene: the backup
replaces each unsafe agent's action) and updates its thresholds by Eq. (1). SAILR replaces an
agent's action by the backup's when its cost advantage over the backup exceeds eta.  A new method,
or a new choice of what a method stores, is one subclass here.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from dsmarl.learners.buffer import sailr_fields
from dsmarl.shield import DynamicShield, ThresholdController, sailr_intervene
from dsmarl.spec import ExperimentSpec, SailrSpec, load_spec
from dsmarl.spec.shield import KNOWN_EVENTS

if TYPE_CHECKING:  # torch loads only where a learner is built (`spec validate` needs none)
    from dsmarl.learners import MATD3


@dataclass(frozen=True)
class Filtered:
    applied: np.ndarray  # (B, n, 2) actions the environment applies
    terminate: np.ndarray | None  # (B,) environments the shield ends before acting, or None
    overridden: np.ndarray  # (B, n) agents whose action was replaced by the backup
    unsafe: np.ndarray | None = None  # (B, n, C) the dynamic shield's verdict per category
    absorbed: np.ndarray | None = None  # (B, n) SAILR: interventions the learner sees as absorbing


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

    def observe_done(self, done: np.ndarray) -> None:
        """Told which environments' episodes just ended (before the next filter call)."""

    def for_new_environments(self) -> PlainMethod:
        """This method for another set of environments (an evaluation): per-episode state fresh."""
        return self

    def state_dict(self) -> dict[str, Any] | None:
        """Per-episode state a checkpoint must hold to resume exactly; None: there is none."""
        return None

    def load_state_dict(self, state: dict[str, Any] | None) -> None:
        pass

    def transitions(self, observations, proposed, filtered, result, mode: str) -> list[dict]:
        """The transitions the replay buffer stores for this step (one batch of B rows each)."""
        return [self.transition(observations, proposed, filtered, result, mode)]

    def transition(self, observations, proposed, filtered: Filtered, result, mode: str) -> dict:
        """The fields of the step's transition, one row per environment."""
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
        self.stores = spec.shield.intervene_stores  # applied | proposed | both

    def replay_fields(self, n_agents: int):
        if self.stores != "applied":
            return {"intervened": ((n_agents,), np.dtype(np.bool_))}
        return None

    def threshold_controller(self) -> ThresholdController:
        return ThresholdController.from_spec(self.spec.shield)

    def filter(self, observations, proposed, mode, thresholds) -> Filtered:
        if mode == "none":
            return super().filter(observations, proposed, mode, thresholds)
        decision = self.shield.apply(observations, proposed, thresholds, mode)
        terminate = decision.terminate if mode == "terminate" else None
        return Filtered(decision.actions, terminate, decision.overridden, decision.unsafe)

    __call__ = filter

    def transition(self, observations, proposed, filtered, result, mode) -> dict:
        fields = super().transition(observations, proposed, filtered, result, mode)
        if filtered.terminate is not None:
            # Terminate mode: the proposal was judged unsafe and never applied; the learner
            # sees it end the episode, with the termination penalty.
            fields["rewards"][result.shield_terminated] = -self.spec.shield.termination_penalty
            fields["actions"] = proposed
        if self.stores == "applied":
            return fields
        if mode == "intervene" and self.stores == "proposed":
            _absorb_proposals(fields, proposed, filtered.overridden, self.spec.env.reward.crash)
        else:
            fields["intervened"] = np.zeros_like(filtered.overridden)
        return fields

    def transitions(self, observations, proposed, filtered, result, mode) -> list[dict]:
        applied = self.transition(observations, proposed, filtered, result, mode)
        if mode != "intervene" or self.stores != "both":
            return [applied]
        # 'both': besides what happened, each environment with an override stores the
        # counterfactual in which the overridden agents' proposals end, absorbing, in a crash.
        rows = np.flatnonzero(filtered.overridden.any(axis=1))
        if rows.size == 0:
            return [applied]
        proposal = {name: np.array(value[rows]) for name, value in applied.items()}
        _absorb_proposals(
            proposal, proposed[rows], filtered.overridden[rows], self.spec.env.reward.crash
        )
        return [applied, proposal]


def _absorb_proposals(
    fields: dict, proposed: np.ndarray, overridden: np.ndarray, penalty: float
) -> None:
    """An overridden agent's learner sees its own proposal end in an absorbing state with the
    crash penalty (the episode itself goes on)."""
    fields["rewards"][overridden] = -penalty
    fields["actions"] = proposed
    fields["intervened"] = overridden


class SailrMethod(PlainMethod):
    """SAILR (Wagener et al. 2021): intervene when Q_c(o, a) - Q_c(o, backup(o)) > eta."""

    kind = "sailr"
    shielded = True

    def __init__(self, spec: ExperimentSpec) -> None:
        super().__init__(spec)
        self.shield = DynamicShield.from_spec(spec.shield, spec.env)  # for its backup policy
        self.sailr = spec.shield.sailr
        self.learner: MATD3 | None = None
        self.latched: np.ndarray | None = None  # (B, n) under the backup until the episode ends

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
        absorbed = intervene
        if self.sailr.backup_until_episode_end:
            if self.latched is None or self.latched.shape != intervene.shape:
                self.latched = np.zeros_like(intervene)
            absorbed = intervene & ~self.latched  # the learner's episode ends here, once
            intervene = intervene | self.latched
            self.latched = intervene.copy()
        applied = np.where(intervene[:, :, None], backup, proposed)
        return Filtered(applied, None, intervene, absorbed=absorbed)

    __call__ = filter

    def observe_done(self, done: np.ndarray) -> None:
        if self.latched is not None:
            self.latched[done] = False

    def for_new_environments(self) -> SailrMethod:
        if not self.sailr.backup_until_episode_end:
            return self
        twin = copy.copy(self)
        twin.latched = None
        return twin

    def state_dict(self) -> dict[str, Any] | None:
        return None if self.latched is None else {"latched": self.latched.copy()}

    def load_state_dict(self, state: dict[str, Any] | None) -> None:
        self.latched = None if not state else np.asarray(state["latched"]).copy()

    def transition(self, observations, proposed, filtered, result, mode) -> dict:
        fields = super().transition(observations, proposed, filtered, result, mode)
        # The learner sees an intervention as its proposal ending in an absorbing state with the
        # intervention penalty (with the latch, only the first step of it: the backup's later
        # steps are stored as they happened); the cost critic learns from real crashes.
        absorbed = filtered.overridden if filtered.absorbed is None else filtered.absorbed
        fields["rewards"][absorbed] = -self.sailr.intervention_penalty
        fields["actions"] = np.where(absorbed[:, :, None], proposed, filtered.applied)
        fields["intervened"] = absorbed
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


def check_spec(path: str | Path) -> ExperimentSpec:
    """`dsmarl spec validate`: load a spec and build its method (its shield), as `train` would."""
    spec = load_spec(path)
    build_method(spec)
    return spec


def build_learner(spec: ExperimentSpec, env: Any, method: PlainMethod) -> MATD3:
    """MADDPG or MATD3 (spec.learner's settings), with the cost critic the method needs, for a
    vectorised environment `env` (dsmarl.envs.make_vec_env): its agents, observation size and
    force bounds."""
    from dsmarl.learners import learner_class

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
    "check_spec",
    "method_class",
]
