"""The methods of Table I, one object each: what a method does to the policy's proposals before
they reach the environment, and what its replay buffer stores (design §5).

    method = build_method(spec)            # the one place that reads shield.kind
    learner = build_learner(spec, env, method)
    method.bind(learner)                   # SAILR builds its cost critic beside the learner
    filtered = method.filter(observations, proposed, mode, thresholds)
    result = env.step(filtered.applied, terminate=filtered.terminate)
    method.observe_done(result.done)       # per-episode state (SAILR's backup latch)
    for fields in method.transitions(observations, proposed, filtered, result, mode):
        buffer.add(**fields)
    losses = learner.update(batch) | method.learn(batch)   # SAILR: its cost critic's step

Plain MADDPG / MATD3 pass proposals through (method_base.py). DS-MARL (here) filters them with
the dynamic shield in the phase's mode (terminate: the episode ends before an unsafe action;
intervene: the backup replaces each unsafe agent's action) and updates its thresholds by Eq. (1).
SAILR (sailr_method.py) replaces an agent's action by the backup's when its cost advantage over
the backup exceeds eta. A new method, or a new choice of what a method stores, is one subclass.

Credit (design §5): every stored row holds the joint action that was applied. Where an agent's
proposal was overridden and the method lets its learner see that proposal (DS storing the
proposal, SAILR), the row also says, per agent, which action fills its own slot of its critic's
input (`own_actions`: the proposal); the other agents learn from what happened. A row that must
enter only some agents' losses (the second row of `both`) carries the mask `learns`.

Stopped rows (design §5, what each method stores): a shield termination, an absorbed proposal
and a SAILR intervention stop the learner before the environment answered its action. Under
`shield.stop_target: continue` an overridden proposal leads to what happened, its reward less c,
and a termination is a row stopped in place (`stopped`): the lowest reward the run has seen less
c, bootstrapping from o with `stop_actions`, the backup acting for each agent judged unsafe and
the others keeping their proposals. Under `absorbing` each ends absorbing (`absorbed`) with
reward -c.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dsmarl.learners.buffer import credit_fields, stop_fields
from dsmarl.shield import DynamicShield, ThresholdController
from dsmarl.spec import ExperimentSpec, load_spec
from dsmarl.training.method_base import (
    Filtered,
    PlainMethod,
    with_absorbed_proposals,
    with_penalised_proposals,
)
from dsmarl.training.sailr_method import SailrMethod, cost_critic_seed

if TYPE_CHECKING:
    from dsmarl.learners import MATD3


class DynamicShieldMethod(PlainMethod):
    """DS-MARL (paper §II.B): the dynamic shield, in the phase's mode, at thresholds from Eq. (1)."""

    kind = "dynamic"
    shielded = True
    dynamic = True

    def __init__(self, spec: ExperimentSpec) -> None:
        super().__init__(spec)
        self.shield = DynamicShield.from_spec(spec.shield, spec.env)
        self.stores = spec.shield.intervene_stores  # applied | proposed | both
        self.continues = spec.shield.stop_target == "continue"
        self.reward_floor: float | None = None  # the lowest reward any agent has had so far

    def replay_fields(self, n_agents: int, action_dim: int):
        fields = {}
        if self.stores != "applied":
            fields |= credit_fields(n_agents, action_dim, masked=self.stores == "both")
        if self.continues:
            fields |= stop_fields(n_agents, action_dim)
        return fields or None

    def state_dict(self) -> dict[str, Any] | None:
        return {"reward_floor": self.reward_floor} if self.continues else None

    def load_state_dict(self, state: dict[str, Any] | None) -> None:
        if self.continues:
            self.reward_floor = None if not state else state.get("reward_floor")

    def threshold_controller(self) -> ThresholdController:
        return ThresholdController.from_spec(self.spec.shield, self.spec.threshold_floors())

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
            # sees it stop the episode, with the termination penalty.
            fields["rewards"][result.shield_terminated] = -self.spec.shield.termination_penalty
            fields["actions"] = proposed
        if self.continues:
            return self._continuing(fields, observations, proposed, filtered, result, mode)
        if self.stores == "applied":
            return fields
        nobody = np.zeros_like(filtered.overridden)
        if mode == "intervene" and self.stores == "proposed":
            return with_absorbed_proposals(fields, proposed, filtered.overridden, self.penalty)
        fields.update(own_actions=fields["actions"], absorbed=nobody)
        if self.stores == "both":
            fields["learns"] = ~nobody
        return fields

    def transitions(self, observations, proposed, filtered, result, mode) -> list[dict]:
        applied = self.transition(observations, proposed, filtered, result, mode)
        if mode != "intervene" or self.stores != "both":
            return [applied]
        # 'both': besides what happened, which every agent learns from, each environment with an
        # override stores a row in which the overridden agents' proposals end, absorbing, with
        # the penalty; only they learn from it.
        rows = np.flatnonzero(filtered.overridden.any(axis=1))
        if rows.size == 0:
            return [applied]
        proposal = {name: np.array(value[rows]) for name, value in applied.items()}
        overridden = filtered.overridden[rows]
        if self.continues:
            with_penalised_proposals(proposal, proposed[rows], overridden, self.penalty)
        else:
            with_absorbed_proposals(proposal, proposed[rows], overridden, self.penalty)
        proposal["learns"] = overridden.copy()
        return [applied, proposal]

    def _continuing(self, fields, observations, proposed, filtered, result, mode) -> dict:
        """stop_target continue (design §5, what each method stores): a terminated environment's
        row is stopped in place, with the lowest reward the run has seen less c, bootstrapping
        from o with the backup acting for the agents judged unsafe; an overridden agent that
        stores its proposal learns what happened to it, less c."""
        terminated = (
            result.shield_terminated
            if filtered.terminate is not None
            else np.zeros(len(proposed), bool)
        )
        self._observe_rewards(fields["rewards"][~terminated])
        fields["stopped"] = terminated.copy()
        fields["stop_actions"] = np.array(fields["actions"], dtype=np.float32)
        if terminated.any():
            rows = np.flatnonzero(terminated)
            c = self.spec.shield.termination_penalty
            fields["rewards"][rows] = (0.0 if self.reward_floor is None else self.reward_floor) - c
            unsafe = filtered.unsafe[rows].any(axis=2)[:, :, None]
            backup = self.shield.backup(observations[rows])
            fields["stop_actions"][rows] = np.where(unsafe, backup, proposed[rows])
        if self.stores == "applied":
            return fields
        fields.update(own_actions=fields["actions"], absorbed=np.zeros_like(filtered.overridden))
        if mode == "intervene" and self.stores == "proposed":
            with_penalised_proposals(fields, proposed, filtered.overridden, self.penalty)
        if self.stores == "both":
            fields["learns"] = np.ones_like(filtered.overridden)
        return fields

    def _observe_rewards(self, rewards: np.ndarray) -> None:
        if rewards.size:
            lowest = float(rewards.min())
            self.reward_floor = (
                lowest if self.reward_floor is None else min(self.reward_floor, lowest)
            )

    @property
    def penalty(self) -> float:
        """The reward of an overridden proposal's absorbing row (shield.proposal_penalty)."""
        return self.spec.absorbed_proposal_penalty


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
    """`dsmarl spec validate`: load a spec and build its method (its shield), as `train` would,
    and try its shield's plugins on the task's first observations."""
    from dsmarl.training.shield_probe import probe_spec_file

    spec = load_spec(path)
    build_method(spec)
    probe_spec_file(spec, path)
    return spec


def build_learner(
    spec: ExperimentSpec, env: Any, method: PlainMethod, device: str = "cpu"
) -> MATD3:
    """MADDPG or MATD3 (spec.learner's settings) on `device` for a vectorised environment
    `env` (dsmarl.envs.make_vec_env): its agents, observation and action sizes and force bounds."""
    from dsmarl.learners import learner_class

    return learner_class(spec.learner)(
        spec.learner, env.n_agents, env.obs_dim, action_dim=env.action_dim,
        action_low=env.action_low, action_high=env.action_high, seed=spec.seed, device=device,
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
    "cost_critic_seed",
    "method_class",
]
