"""`StepResult`: what one vectorised step of B environments returns, whichever the task.

`VecFlockingEnv` (the flocking task) and `VecParallelEnv` (B copies of a PettingZoo task) both
return it, so the trainer, the methods and the evaluation read one contract (design §15).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class StepResult(NamedTuple):
    """What a vectorised environment's `step` returns; every array has B (= num_envs) rows.

    For an environment whose episode ended in this step (`done[k]`):
      - `observations[k]` is the FIRST observation of the next episode (it was reset already);
      - `final_observations[k]` is the last observation of the episode that ended (the next
        observation for the replay buffer); for a shield termination, the observation the
        terminated action was proposed from (the state did not move);
      - the flags and `rewards[k]` describe the ended episode's last step;
      - `episode_length[k]` is the ended episode's length in steps (a shield termination does
        not count the refused step).
    For any other environment `final_observations[k] == observations[k]` and
    `episode_length[k]` is the number of steps taken so far in the running episode.
    """

    observations: np.ndarray  # (B, n, D) float64
    final_observations: np.ndarray  # (B, n, D) float64
    rewards: np.ndarray  # (B, n) each agent's reward (flocking: the team's, the same for all)
    done: np.ndarray  # (B,) episode ended for any reason
    success: np.ndarray  # (B,) the task's success (flocking: every agent inside the target)
    unsafe_col: np.ndarray  # (B,) event col (flocking: a disc overlaps an obstacle after the move)
    unsafe_cross: np.ndarray  # (B,) event cross (two agents' discs overlap after the move)
    agent_unsafe_col: np.ndarray  # (B, n) the agents that took part in event col
    agent_unsafe_cross: np.ndarray  # (B, n)
    out_of_arena: np.ndarray  # (B,) some agent's centre left the arena (flocking only)
    truncated: np.ndarray  # (B,) time limit reached with no terminal event (bootstrap)
    shield_terminated: np.ndarray  # (B,) ended by the shield before the action
    episode_length: np.ndarray  # (B,) int64
