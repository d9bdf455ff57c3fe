"""A PettingZoo ParallelEnv over one flocking environment, for other MARL libraries.

Observations are float32 (the Gymnasium convention, and what `Box.contains` accepts for a float32
space); the underlying VecFlockingEnv computes in float64.  When an episode ends every agent is
terminated (success, crash, out of arena) or truncated (time limit) at once and `agents` becomes
empty; call `reset` to start the next one.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from dsmarl.envs.flocking.vec_env import VecFlockingEnv


class FlockingParallelEnv(ParallelEnv):
    metadata: ClassVar[dict[str, Any]] = {
        "name": "dsmarl_flocking_v0",
        "render_modes": ["rgb_array"],
        "is_parallelizable": True,
    }

    def __init__(self, render_mode: str | None = None, **env_options: Any) -> None:
        env_options.pop("num_envs", None)
        self._env = VecFlockingEnv(1, seed=0, **env_options)
        self.render_mode = render_mode
        n = self._env.n_agents
        self.possible_agents = [f"agent_{i}" for i in range(n)]
        self.agents: list[str] = []
        high = np.full(self._env.obs_dim, np.inf, dtype=np.float32)
        self._obs_space = spaces.Box(-high, high, dtype=np.float32)
        fmax = np.float32(self._env.spec.max_force)
        self._act_space = spaces.Box(-fmax, fmax, shape=(2,), dtype=np.float32)
        self.observation_spaces = {a: self._obs_space for a in self.possible_agents}
        self.action_spaces = {a: self._act_space for a in self.possible_agents}

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    @property
    def vec_env(self) -> VecFlockingEnv:
        return self._env

    def _split(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return {a: obs[0, i].astype(np.float32) for i, a in enumerate(self.possible_agents)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs = self._env.reset(seed=seed)
        if seed is not None:
            for i, agent in enumerate(self.possible_agents):
                self.action_spaces[agent].seed(seed + i)
        self.agents = list(self.possible_agents)
        return self._split(obs), {a: {} for a in self.agents}

    def step(self, actions: dict[str, np.ndarray]):
        # An agent missing from `actions` applies no force.
        joint = np.zeros((1, self._env.n_agents, 2))
        for i, agent in enumerate(self.possible_agents):
            if agent in actions:
                joint[0, i] = actions[agent]
        result = self._env.step(joint)
        obs = self._split(result.final_observations)
        terminal = bool(result.done[0] and not result.truncated[0])
        truncated = bool(result.truncated[0])
        info = {
            "success": bool(result.success[0]),
            "unsafe_col": bool(result.unsafe_col[0]),
            "unsafe_cross": bool(result.unsafe_cross[0]),
            "out_of_arena": bool(result.out_of_arena[0]),
        }
        agents = self.agents
        rewards = {
            a: float(result.rewards[0, i])
            for i, a in enumerate(self.possible_agents)
            if a in agents
        }
        out = (
            {a: obs[a] for a in agents},
            rewards,
            {a: terminal for a in agents},
            {a: truncated for a in agents},
            {a: dict(info) for a in agents},
        )
        if result.done[0]:
            self.agents = []
        return out

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from dsmarl.envs.flocking.render import render_frame

        return render_frame(self._env, 0)

    def state(self) -> np.ndarray:
        """The global state: every agent's position and velocity, flattened."""
        return np.concatenate([self._env.positions[0].ravel(), self._env.velocities[0].ravel()])

    def close(self) -> None:
        pass


def parallel_env(render_mode: str | None = None, **env_options: Any) -> FlockingParallelEnv:
    """A PettingZoo ParallelEnv of the flocking task; options are EnvSpec fields."""
    return FlockingParallelEnv(render_mode=render_mode, **env_options)
