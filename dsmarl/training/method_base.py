"""What every method shares (dsmarl.training.methods): the filtered step (`Filtered`), the plain
method that passes proposals through (`PlainMethod`, MADDPG / MATD3 without a shield), and the
two ways an overridden agent's learner is shown its proposal (design §5, credit):

    with_penalised_proposals   stop_target continue: the proposal leads to what happened, its
                               reward less c, bootstrapping from o' as any row does
    with_absorbed_proposals    stop_target absorbing: the proposal ends absorbing with reward -c

In both the agent's own slot of its critic's input holds the proposal (`own_actions`) and every
other agent's row is what happened.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from dsmarl.shield import ThresholdController
from dsmarl.spec import ExperimentSpec

if TYPE_CHECKING:  # torch loads only where a learner is built (`spec validate` needs none)
    from dsmarl.learners import MATD3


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


def with_penalised_proposals(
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


def with_absorbed_proposals(
    fields: dict, proposed: np.ndarray, absorbed: np.ndarray, penalty: float
) -> dict:
    """Each absorbed agent's learner sees its own proposal end in an absorbing state with the
    penalty: its own slot holds the proposal, the others' the actions they applied, and its
    reward is -penalty (the episode itself goes on). Every other agent's row is what happened."""
    fields["rewards"][absorbed] = -penalty
    fields["own_actions"] = np.where(absorbed[:, :, None], proposed, fields["actions"])
    fields["absorbed"] = absorbed.copy()
    return fields
