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

Plain MADDPG / MATD3 pass proposals through. DS-MARL filters them with the dynamic shield in
the phase's mode (terminate: the episode ends before an unsafe action; intervene: the backup
replaces each unsafe agent's action) and updates its thresholds by Eq. (1). SAILR replaces an
agent's action by the backup's when its cost advantage over the backup exceeds eta.  A new method,
or a new choice of what a method stores, is one subclass here.

Credit (design §5): every stored row holds the joint action that was applied. Where an agent's
proposal was overridden and the method lets its learner see that proposal end (DS storing the
proposal, SAILR), the row also says, per agent, which action fills its own slot of its critic's
input (`own_actions`: the proposal) and that its row is stopped with the penalty c
(`absorbed`); the other agents learn from what happened. A row that must enter only some agents'
losses (the second row of `both`) carries the mask `learns`.

Stopped rows (design §5, what each method stores): a shield termination, an absorbed proposal and a SAILR intervention
stop the learner before the environment answered. Under `shield.stop_target: backup` such a row
carries `stop_actions`, the joint action with which the backup acts in the stopped agents' place
(a terminated environment: the backup for each agent judged unsafe, the others' proposals; an
override: the joint action applied), and its target is the target critics' value of it at the
same observation less c; under `absorbing` it ends with reward -c.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from dsmarl.learners.buffer import cost_fields, credit_fields, stop_fields
from dsmarl.shield import DynamicShield, ThresholdController, sailr_intervene
from dsmarl.spec import ExperimentSpec, load_spec

if TYPE_CHECKING:  # torch loads only where a learner is built (`spec validate` needs none)
    from dsmarl.learners import MATD3, CostCritic


@dataclass(frozen=True)
class Filtered:
    applied: np.ndarray  # (B, n, A) actions the environment applies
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
    def replay_fields(
        self, n_agents: int, action_dim: int
    ) -> dict[str, tuple[tuple[int, ...], np.dtype]] | None:
        """Replay-buffer fields beyond (o, a, r, o', terminal)."""
        return None

    def bind(self, learner: MATD3) -> None:
        """Called once the learner exists."""

    def learn(self, batch: dict[str, np.ndarray]) -> dict[str, float]:
        """What the method itself learns from a replay batch, beside the learner; its losses."""
        return {}

    def policy_state(self) -> dict[str, Any] | None:
        """What the trained policy file keeps of the method (SAILR: its cost critic)."""
        return None

    def load_policy_state(self, state: dict[str, Any] | None) -> None:
        pass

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
            return _with_credit(fields, proposed, filtered.overridden, self.penalty)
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
            _with_penalised_proposals(proposal, proposed[rows], overridden, self.penalty)
        else:
            _with_credit(proposal, proposed[rows], overridden, self.penalty)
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
            _with_penalised_proposals(fields, proposed, filtered.overridden, self.penalty)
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


def _with_penalised_proposals(
    fields: dict, proposed: np.ndarray, overridden: np.ndarray, penalty: float
) -> dict:
    """stop_target continue: each overridden agent's learner sees its own proposal lead to what
    happened (the reward the backup's action earned and o'), less the penalty: its own slot
    holds the proposal, the others' the actions they applied. Every other agent's row is what
    happened."""
    fields["rewards"][overridden] -= penalty
    fields["own_actions"] = np.where(overridden[:, :, None], proposed, fields["actions"])
    fields["absorbed"] = np.zeros_like(overridden)
    return fields


def _with_credit(fields: dict, proposed: np.ndarray, absorbed: np.ndarray, penalty: float) -> dict:
    """Each absorbed agent's learner sees its own proposal end in an absorbing state with the
    penalty: its own slot holds the proposal, the others' the actions they applied, and its
    reward is -penalty (the episode itself goes on). Every other agent's row is what happened."""
    fields["rewards"][absorbed] = -penalty
    fields["own_actions"] = np.where(absorbed[:, :, None], proposed, fields["actions"])
    fields["absorbed"] = absorbed.copy()
    return fields


class SailrMethod(PlainMethod):
    """SAILR (Wagener et al. 2021): intervene when Q_c(o, a) - Q_c(o, backup(o)) > eta."""

    kind = "sailr"
    shielded = True

    def __init__(self, spec: ExperimentSpec) -> None:
        super().__init__(spec)
        self.shield = DynamicShield.from_spec(spec.shield, spec.env)  # for its backup policy
        self.sailr = spec.shield.sailr
        self.cost_critic: CostCritic | None = None
        self.latched: np.ndarray | None = None  # (B, n) under the backup until the episode ends

    def replay_fields(self, n_agents: int, action_dim: int):
        return credit_fields(n_agents, action_dim) | cost_fields(n_agents, action_dim)

    def bind(self, learner: MATD3) -> None:
        """SAILR's cost critic: each agent's Q_c(o_i, a_i) of the backup policy, shaped as the
        learner's networks and on its device (the learner itself stays plain MATD3 / MADDPG)."""
        from dsmarl.learners import CostCritic

        spec = learner.spec
        self.cost_critic = CostCritic(
            learner.n_agents, learner.obs_dim, learner.action_dim, spec.hidden_sizes,
            lr=self.sailr.cost_lr, gamma=self.sailr.cost_gamma, tau=spec.tau,
            grad_clip=spec.grad_clip, seed=cost_critic_seed(self.spec.seed), device=learner.device,
        )  # fmt: skip

    def learn(self, batch: dict[str, np.ndarray]) -> dict[str, float]:
        """One step of the cost critic on the applied actions and real crashes (design §7)."""
        if self.cost_critic is None:
            raise RuntimeError("SAILR learns its cost critic once bound: call bind() first")
        return {"cost_loss": self.cost_critic.learn(batch)}

    def policy_state(self) -> dict[str, Any]:
        return {"cost_critic": self.cost_critic.state_dict()}

    def load_policy_state(self, state: dict[str, Any] | None) -> None:
        if not state or "cost_critic" not in state:
            raise ValueError("a SAILR policy needs its cost critic, which the file does not hold")
        self.cost_critic.load_state_dict(state["cost_critic"])

    def filter(self, observations, proposed, mode, thresholds) -> Filtered:
        if mode == "none":
            return super().filter(observations, proposed, mode, thresholds)
        if self.cost_critic is None:
            raise RuntimeError("SAILR's filter needs its cost critic: call bind() first")
        backup = self.shield.backup(observations)
        q_proposed = self.cost_critic.evaluate(observations, proposed)
        q_backup = self.cost_critic.evaluate(observations, backup)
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

    def state_dict(self) -> dict[str, Any]:
        state: dict[str, Any] = {"cost_critic": self.cost_critic.state_dict()}
        if self.latched is not None:
            state["latched"] = self.latched.copy()
        return state

    def load_state_dict(self, state: dict[str, Any] | None) -> None:
        if not state or "cost_critic" not in state:
            raise ValueError(
                "the checkpoint holds no SAILR cost critic of its method (a checkpoint written "
                "while the learner held it): its training cannot continue with this dsmarl"
            )
        self.latched = np.asarray(state["latched"]).copy() if "latched" in state else None
        self.cost_critic.load_state_dict(state["cost_critic"])

    def transition(self, observations, proposed, filtered, result, mode) -> dict:
        fields = super().transition(observations, proposed, filtered, result, mode)
        # An intervened agent's learner sees its proposal end in an absorbing state with the
        # intervention penalty (with the latch, only the first step of it: the backup's later
        # steps are stored as they happened); the others, and the cost critic, what happened.
        absorbed = filtered.overridden if filtered.absorbed is None else filtered.absorbed
        if self.spec.shield.stop_target == "continue":
            _with_penalised_proposals(fields, proposed, absorbed, self.sailr.intervention_penalty)
        else:
            _with_credit(fields, proposed, absorbed, self.sailr.intervention_penalty)
        crashed = np.zeros_like(absorbed)
        for agents in result.agent_unsafe.values():  # a real unsafety of any of the task's events
            crashed |= agents
        fields["cost"] = crashed.astype(np.float32)
        fields["next_backup_actions"] = self.shield.backup(result.final_observations)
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


def cost_critic_seed(seed: int) -> int:
    """The seed of SAILR's cost critic's initial weights, a stream of its own from the run seed."""
    return int(np.random.SeedSequence([seed, 0xC057]).generate_state(1, np.uint64)[0] >> 1)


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
