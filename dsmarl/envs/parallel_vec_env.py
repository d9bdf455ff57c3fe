"""`VecParallelEnv`: B copies of a PettingZoo ParallelEnv behind `VecFlockingEnv`'s interface.

The trainer, the methods and the greedy evaluation step a vector of environments in forces:
`step(forces (B, n, A), terminate (B,)) -> StepResult`, with `reset`, `observe`, `get_state` and
`set_state`.  This class gives a PettingZoo task (`env: {kind: pettingzoo}`, design §15) that
interface:

- forces become the environment's actions through the task's action map, and the copies are
  stepped one after the other (each is its own Python object; the arrays around them are built
  once per step for all B);
- the real unsafety events and success come from the task's outcome function, for all stepped
  copies at once; an event need not end the episode (MPE's collisions end nothing), so
  `unsafe_<event>` says whether it happened at any step of the episode so far, and at its last
  step whether it happened in the episode;
- a copy whose episode ends is reset at once (its next observation is the new episode's first,
  as in the flocking kernels); `terminate[k]` ends copy k before its actions are applied;
- episode j of copy k starts from `reset(seed=hash(seed, k, j))`, so a copy's episodes do not
  depend on what the other copies do, and the state of a copy is its episode's seed and the
  actions applied since: `get_state` holds those, and `set_state` replays them.  A PettingZoo
  environment keeps its state in Python objects of its own making; replaying is the one way
  to restore it that works for any environment whose steps depend only on its seed and its
  actions (checked: a replay that does not reach the saved observations is an error).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dsmarl.envs.step_result import StepResult

_EPISODE_SEED_KEY = 0x9E3779B9  # the episode seeds' own stream, apart from every other


def episode_seed(seed: int, copy: int, episode: int) -> int:
    """The seed of episode `episode` of copy `copy` of a run seeded `seed`."""
    sequence = np.random.SeedSequence([seed, _EPISODE_SEED_KEY, copy, episode])
    return int(sequence.generate_state(1, dtype=np.uint32)[0])


class ReplayMismatchError(RuntimeError):
    """Replaying a copy's saved actions did not reach its saved observations."""


class VecParallelEnv:
    """B copies of the PettingZoo task `task` (a validated `PettingZooEnvSpec`), stepped in forces."""

    def __init__(self, task: Any, num_envs: int | None = None, seed: int = 0) -> None:
        self.spec = task
        self.events = tuple(task.events)
        self.outcome_names: tuple[str, ...] = ()
        self.num_envs = b = int(num_envs if num_envs is not None else task.num_envs)
        self.agents = task.task.agents
        self.n_agents = n = len(self.agents)
        self.obs_dim = task.obs_dim
        self.layout = task.layout()
        self.action_map = task.action_map_object()
        bound = float(self.action_map.force_bound)
        self.action_dim = task.action_dim
        self.action_low = np.full(self.action_dim, -bound)
        self.action_high = np.full(self.action_dim, bound)
        self.envs = [task.make_env() for _ in range(b)]
        self._dtype = self.envs[0].action_space(self.agents[0]).dtype
        self._seed = int(seed)
        self._episodes = np.zeros(b, dtype=np.int64)  # episodes started, per copy
        self._steps = np.zeros(b, dtype=np.int64)  # steps of the running episode
        self._log = np.zeros((b, 32, n, *task.task.action_shape), dtype=self._dtype)
        self._obs = np.zeros((b, n, self.obs_dim))
        self._happened = np.zeros((len(self.events), b), dtype=bool)  # events so far, per copy
        self._reset_copies(range(b))

    # -- episodes ---------------------------------------------------------------------------
    def _reset_copies(self, copies) -> None:
        for k in copies:
            observations, _ = self.envs[k].reset(
                seed=episode_seed(self._seed, k, int(self._episodes[k]))
            )
            self._obs[k] = [observations[a] for a in self.agents]
            self._episodes[k] += 1
            self._steps[k] = 0
            self._happened[:, k] = False

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Start a new episode in every copy; (B, n, D) observations.  With a seed, the copies'
        episode seeds are derived from it afresh; without one, they continue."""
        if seed is not None:
            self._seed = int(seed)
            self._episodes[:] = 0
        self._reset_copies(range(self.num_envs))
        return self._obs.copy()

    def observe(self) -> np.ndarray:
        return self._obs.copy()

    # -- stepping ---------------------------------------------------------------------------
    def step(self, forces: np.ndarray, terminate: np.ndarray | None = None) -> StepResult:
        """Apply `forces` (B, n, A); `terminate` (B,) ends those copies first (see StepResult)."""
        b, n = self.num_envs, self.n_agents
        forces = np.asarray(forces, dtype=np.float64)
        if forces.shape != (b, n, self.action_dim):
            raise ValueError(
                f"actions must have shape {(b, n, self.action_dim)}, got {forces.shape}"
            )
        ended = np.zeros(b, dtype=bool) if terminate is None else np.asarray(terminate, bool)
        if ended.shape != (b,):
            raise ValueError(f"terminate must have shape {(b,)}, got {ended.shape}")
        actions = self.action_map.to_action(forces).astype(self._dtype)
        stepped = np.flatnonzero(~ended)
        self._log_actions(stepped, actions)
        before = self._obs.copy()
        rewards = np.zeros((b, n))
        terminated = np.zeros(b, dtype=bool)
        truncated = np.zeros(b, dtype=bool)
        infos: list[dict] = []
        for k in stepped.tolist():
            observations, reward, terminations, truncations, info = self.envs[k].step(
                dict(zip(self.agents, actions[k], strict=True))
            )
            self._obs[k] = [observations[a] for a in self.agents]
            rewards[k] = [reward[a] for a in self.agents]
            terminated[k] = any(terminations.values())
            truncated[k] = any(truncations.values())
            infos.append(info)
        self._steps[stepped] += 1
        outcomes = self.spec.step_outcomes(before[stepped], self._obs[stepped], infos)
        agent_events = {}
        for e, event in enumerate(self.events):
            flags = np.zeros((b, n), dtype=bool)
            flags[stepped] = outcomes.events[event]
            agent_events[event] = flags
            self._happened[e] |= flags.any(axis=1)
        happened = self._happened.copy()
        success = np.zeros(b, dtype=bool)
        success[stepped] = outcomes.success
        done = ended | terminated | truncated
        final = self._obs.copy()
        final[ended] = before[ended]
        lengths = self._steps.copy()
        finished = np.flatnonzero(done)
        self._reset_copies(finished.tolist())
        return StepResult(
            observations=self._obs.copy(),
            final_observations=final,
            rewards=rewards,
            done=done,
            success=success & done,
            unsafe={event: happened[e] for e, event in enumerate(self.events)},
            agent_unsafe=agent_events,
            truncated=truncated & ~terminated,
            shield_terminated=ended,
            episode_length=lengths,
        )

    def _log_actions(self, copies: np.ndarray, actions: np.ndarray) -> None:
        """Keep the actions applied since each copy's reset (its state, with the seed)."""
        if copies.size:
            self._grow_log(int(self._steps[copies].max()) + 1)
            self._log[copies, self._steps[copies]] = actions[copies]

    def _grow_log(self, length: int) -> None:
        while length > self._log.shape[1]:
            grown = np.zeros((self.num_envs, 2 * self._log.shape[1], *self._log.shape[2:]))
            grown[:, : self._log.shape[1]] = self._log
            self._log = grown.astype(self._dtype)

    # -- checkpointing ----------------------------------------------------------------------
    def get_state(self) -> dict[str, np.ndarray]:
        """Every copy's episode (its seed's index) and the actions applied in it so far."""
        longest = int(self._steps.max())
        return {
            "seed": np.array([self._seed], dtype=np.int64),
            "episodes": self._episodes.copy(),
            "steps": self._steps.copy(),
            "actions": self._log[:, :longest].copy(),
            "happened": self._happened.copy(),
            "observations": self._obs.copy(),
        }

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Restore a `get_state()` dict: reset every copy with its episode's seed and replay."""
        episodes = np.asarray(state["episodes"], dtype=np.int64)
        if episodes.shape != (self.num_envs,):
            raise ValueError(f"state has {episodes.shape[0]} copies, this has {self.num_envs}")
        self._seed = int(np.asarray(state["seed"])[0])
        self._episodes[:] = episodes - 1
        self._reset_copies(range(self.num_envs))
        steps = np.asarray(state["steps"], dtype=np.int64)
        actions = np.asarray(state["actions"])
        for k in range(self.num_envs):
            for t in range(int(steps[k])):
                observations, *_ = self.envs[k].step(
                    dict(zip(self.agents, actions[k, t], strict=True))
                )
            if steps[k]:
                self._obs[k] = [observations[a] for a in self.agents]
        self._steps[:] = steps
        self._grow_log(actions.shape[1])
        self._log[:] = 0
        self._log[:, : actions.shape[1]] = actions
        self._happened[:] = np.asarray(state["happened"], dtype=bool)
        if not np.array_equal(self._obs, np.asarray(state["observations"])):
            raise ReplayMismatchError(
                "replaying the saved actions from the episodes' seeds did not reach the saved "
                "observations: the environment's steps depend on more than its seed and actions"
            )

    def recycle(self, result: StepResult) -> None:
        """A step's result given back; its arrays are fresh every step, so nothing to keep."""

    def close(self) -> None:
        for env in self.envs:
            env.close()
