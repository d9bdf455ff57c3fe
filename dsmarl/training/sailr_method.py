"""SAILR (Wagener, Boots, Cheng 2021; design §7) as a method: it intervenes when its cost
critic judges an agent's proposal worse than the backup's action by more than eta, and its
learner is shown the intervened proposal (design §5, credit)."""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING, Any

import numpy as np

from dsmarl.learners.buffer import cost_fields, credit_fields
from dsmarl.shield import DynamicShield, sailr_intervene
from dsmarl.spec import ExperimentSpec
from dsmarl.training.method_base import (
    Filtered,
    PlainMethod,
    with_absorbed_proposals,
    with_penalised_proposals,
)

if TYPE_CHECKING:
    from dsmarl.learners import MATD3, CostCritic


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
            with_penalised_proposals(fields, proposed, absorbed, self.sailr.intervention_penalty)
        else:
            with_absorbed_proposals(fields, proposed, absorbed, self.sailr.intervention_penalty)
        crashed = np.zeros_like(absorbed)
        for agents in result.agent_unsafe.values():  # a real unsafety of any of the task's events
            crashed |= agents
        fields["cost"] = crashed.astype(np.float32)
        fields["next_backup_actions"] = self.shield.backup(result.final_observations)
        return fields


def cost_critic_seed(seed: int) -> int:
    """The seed of SAILR's cost critic's initial weights, a stream of its own from the run seed."""
    return int(np.random.SeedSequence([seed, 0xC057]).generate_state(1, np.uint64)[0] >> 1)
