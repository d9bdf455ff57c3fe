"""`StepResult`: what one vectorised step of B environments returns, whichever the task.

`VecFlockingEnv` (the flocking task), `VecParallelEnv` (B copies of a PettingZoo task) and a
task's kernel (`VecSpreadEnv`) all return it, so the trainer, the methods and the evaluation
read one contract (design §15). The unsafety events and the task's own ends of an episode are
the task's: dicts keyed by the names it reports (`env.events`, `env.outcome_names`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import numpy as np


class StepResult(NamedTuple):
    """What a vectorised environment's `step` returns; every array has B (= num_envs) rows.

    For an environment whose episode ended in this step (`done[k]`):
      - `observations[k]` is the FIRST observation of the next episode (it was reset already);
      - `final_observations[k]` is the last observation of the episode that ended (the next
        observation for the replay buffer); for a shield termination, the observation the
        terminated action was proposed from (the state did not move);
      - the flags and `rewards[k]` describe the ended episode's last step, and `unsafe[e][k]`
        whether event e happened in that episode;
      - `episode_length[k]` is the ended episode's length in steps (a shield termination does
        not count the refused step).
    For any other environment `final_observations[k] == observations[k]` and
    `episode_length[k]` is the number of steps taken so far in the running episode.

    `result.unsafe_<event>`, `result.agent_unsafe_<event>` and `result.<outcome>` read the
    dicts' entries by name.
    """

    observations: np.ndarray  # (B, n, D) float64
    final_observations: np.ndarray  # (B, n, D) float64
    rewards: np.ndarray  # (B, n) each agent's reward (flocking: the team's, the same for all)
    done: np.ndarray  # (B,) episode ended for any reason
    success: np.ndarray  # (B,) the task's success
    unsafe: Mapping[str, np.ndarray]  # event -> (B,): a real unsafety of that event happened
    agent_unsafe: Mapping[str, np.ndarray]  # event -> (B, n): the agents that took part
    truncated: np.ndarray  # (B,) time limit reached with no terminal event (bootstrap)
    shield_terminated: np.ndarray  # (B,) ended by the shield before the action
    episode_length: np.ndarray  # (B,) int64
    # the task's own ends of an episode beside success and the time limit (flocking: an agent
    # left the arena, `out_of_arena`), name -> (B,)
    outcomes: Mapping[str, np.ndarray] = {}

    def differences(self, other: StepResult) -> list[str]:
        """The fields (and for the dicts, the keys) in which two results differ (NaN equal to
        NaN): empty when two environments took the same step."""
        differing = []
        for name, mine in zip(self._fields, self, strict=True):
            theirs = getattr(other, name)
            if isinstance(mine, Mapping):
                if set(mine) != set(theirs):
                    differing.append(f"{name} (keys)")
                differing += [
                    f"{name}[{key!r}]"
                    for key in mine
                    if key in theirs and not np.array_equal(mine[key], theirs[key], equal_nan=True)
                ]
            elif not np.array_equal(mine, theirs, equal_nan=mine.dtype.kind == "f"):
                differing.append(name)
        return differing

    def __getattr__(self, name: str) -> np.ndarray:
        for prefix, table in (("agent_unsafe_", "agent_unsafe"), ("unsafe_", "unsafe")):
            if name.startswith(prefix):
                flags = getattr(self, table)
                if name[len(prefix) :] in flags:
                    return flags[name[len(prefix) :]]
        if name in self.outcomes:
            return self.outcomes[name]
        raise AttributeError(f"StepResult has no {name!r} (events {list(self.unsafe)})")
