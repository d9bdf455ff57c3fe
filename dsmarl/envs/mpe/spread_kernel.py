"""MPE's simple_spread as one numba kernel over B environments (design §15).

`VecSpreadEnv` is `mpe2.simple_spread_v4` (continuous actions, full observability) step for
step, behind the interface the trainer steps (forces in, `StepResult` out), for a spec that
names it as its environment's kernel (`env: {kind: pettingzoo, kernel: mpe_spread, ...}`). It
keeps `VecParallelEnv`'s episodes: episode j of copy k starts from the state mpe2's
`reset(seed=episode_seed(seed, k, j))` draws, so a run on the kernel is the run on mpe2's own
environments, with the same numbers (tests/envs/test_mpe_spread_kernel.py checks it against
mpe2 on thousands of random episodes, bit for bit in float64 and in the float32 observations).

What it computes, in mpe2 1.2.0's order of operations (`_mpe_utils/core.py`, `simple_env.py`,
`simple_spread/simple_spread.py`):

- the force u_i = 5 * (a2 - a1, a4 - a3) of MPE's action a = force_to_action(f) in float32, which
  is 5 * float32(clip(f, -1, 1));
- contact forces between every pair of agents (i < j, in order): with d = p_i - p_j,
  penetration = logaddexp(0, -(|d| - 0.3) / 1e-3) * 1e-3, F = 100 d / |d| * penetration, added to
  agent i and subtracted from agent j (landmarks do not collide);
- p <- p + v dt, then v <- v (1 - 0.25) + (F / m) dt (dt 0.1, m 1, no speed limit);
- reward_i = (1 - local_ratio) * -sum_k min_i |p_i - l_k| + local_ratio * -(agents within 0.3
  of agent i); observation_i = [v_i, p_i, l_k - p_i for every landmark, p_j - p_i for every
  other agent in order, zeros for the silent agents' communication], as float32.

The episode ends at `max_cycles` steps (a truncation; simple_spread_v4 has no other end unless
terminate_on_success, which the kernel refuses). Events and success are the task's outcome
function's (`mpe_spread`), applied to the observations before and after each step, as for
the copies of `VecParallelEnv`.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from dsmarl.core.registry import env_kernels
from dsmarl.envs.parallel_vec_env import episode_seed
from dsmarl.envs.step_result import StepResult

FACTORY = "mpe2.simple_spread_v4:parallel_env"
SENSITIVITY = 5.0  # MPE's default agent acceleration
AGENT_SIZE = 0.15
CONTACT_FORCE = 100.0
CONTACT_MARGIN = 1e-3
DT = 0.1
DAMPING = 0.25
MASS = 1.0
# simple_spread_v4's keyword arguments and the values the kernel implements (None: any).
SUPPORTED_KWARGS: dict[str, Any] = {
    "N": None,
    "local_ratio": None,
    "max_cycles": None,
    "continuous_actions": True,
    "dynamic_rescaling": None,  # drawing only
    "benchmark_data": False,
    "curriculum": False,
    "terminate_on_success": False,
    "num_agent_neighbors": None,
    "num_landmark_neighbors": None,
    "radius": None,
    "knn_mode": None,
}
_MUST_BE_DEFAULT = ("num_agent_neighbors", "num_landmark_neighbors", "radius")


def unsupported(factory: str, kwargs: dict[str, Any]) -> str | None:
    """Why the kernel cannot stand for `factory(**kwargs)`, or None when it can."""
    if factory != FACTORY:
        return f"the kernel mpe_spread implements {FACTORY}, not {factory}"
    for key, value in kwargs.items():
        if key not in SUPPORTED_KWARGS:
            return f"the kernel mpe_spread does not implement the keyword argument {key!r}"
        wanted = SUPPORTED_KWARGS[key]
        if key in _MUST_BE_DEFAULT and value is not None:
            return f"the kernel mpe_spread implements full observability only ({key}: null)"
        if wanted is not None and value != wanted:
            return f"the kernel mpe_spread implements {key}: {wanted}, not {value!r}"
    if kwargs.get("continuous_actions") is not True:
        return "the kernel mpe_spread implements continuous_actions: true (set it)"
    return None


# ------------------------------------------------------------------------------- the kernel


@numba.njit(cache=True, inline="always", error_model="numpy")
def _logaddexp0(y):
    """numpy's logaddexp(0, y) (npy_logaddexp), operation for operation."""
    if y == 0.0:
        return math.log(2.0)
    tmp = -y
    if tmp > 0:
        return math.log1p(math.exp(-tmp))
    if tmp <= 0:
        return y + math.log1p(math.exp(tmp))
    return tmp  # NaN


@numba.njit(cache=True, inline="always", error_model="numpy")
def _mpe_force(f):
    """MPE's force per unit of sensitivity for the force f written as MPE's float32 action."""
    f = min(max(f, -1.0), 1.0)
    plus = np.float32(max(f, 0.0))
    minus = np.float32(max(-f, 0.0))
    return np.float64(plus - minus)


@numba.njit(cache=True, error_model="numpy")
def spread_step(pos, vel, landmarks, forces, active, local_ratio, obs, rewards):
    """One step of every active environment, in place: pos, vel (B, N, 2) float64; landmarks
    (B, N, 2); forces (B, N, 2); active (B,) bool; writes obs (B, N, D) float32-valued and
    rewards (B, N) for the active environments."""
    b_count, n = pos.shape[0], pos.shape[1]
    contact = AGENT_SIZE + AGENT_SIZE
    push = np.empty((n, 2))
    for b in range(b_count):
        if not active[b]:
            continue
        for i in range(n):
            push[i, 0] = _mpe_force(forces[b, i, 0]) * SENSITIVITY
            push[i, 1] = _mpe_force(forces[b, i, 1]) * SENSITIVITY
        for i in range(n):
            for j in range(i + 1, n):
                dx = pos[b, i, 0] - pos[b, j, 0]
                dy = pos[b, i, 1] - pos[b, j, 1]
                dist = math.sqrt(dx * dx + dy * dy)
                penetration = _logaddexp0(-(dist - contact) / CONTACT_MARGIN) * CONTACT_MARGIN
                fx = CONTACT_FORCE * dx / dist * penetration
                fy = CONTACT_FORCE * dy / dist * penetration
                push[i, 0] = fx + push[i, 0]
                push[i, 1] = fy + push[i, 1]
                push[j, 0] = -fx + push[j, 0]
                push[j, 1] = -fy + push[j, 1]
        for i in range(n):
            for axis in range(2):
                pos[b, i, axis] += vel[b, i, axis] * DT
                vel[b, i, axis] = vel[b, i, axis] * (1 - DAMPING)
                vel[b, i, axis] += (push[i, axis] / MASS) * DT
        _observe(pos, vel, landmarks, b, obs)
        _reward(pos, landmarks, b, local_ratio, rewards)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _observe(pos, vel, landmarks, b, obs):
    n = pos.shape[1]
    for i in range(n):
        c = 0
        for axis in range(2):
            obs[b, i, c] = np.float32(vel[b, i, axis])
            c += 1
        for axis in range(2):
            obs[b, i, c] = np.float32(pos[b, i, axis])
            c += 1
        for k in range(landmarks.shape[1]):
            for axis in range(2):
                obs[b, i, c] = np.float32(landmarks[b, k, axis] - pos[b, i, axis])
                c += 1
        for j in range(n):
            if j != i:
                for axis in range(2):
                    obs[b, i, c] = np.float32(pos[b, j, axis] - pos[b, i, axis])
                    c += 1
        while c < obs.shape[2]:  # the silent agents' communication
            obs[b, i, c] = 0.0
            c += 1


@numba.njit(cache=True, inline="always", error_model="numpy")
def _reward(pos, landmarks, b, local_ratio, rewards):
    n = pos.shape[1]
    contact = AGENT_SIZE + AGENT_SIZE
    total = 0.0
    for k in range(landmarks.shape[1]):
        nearest = np.inf
        for a in range(n):
            dx = pos[b, a, 0] - landmarks[b, k, 0]
            dy = pos[b, a, 1] - landmarks[b, k, 1]
            nearest = min(nearest, math.sqrt(dx * dx + dy * dy))
        total -= nearest
    for i in range(n):
        own = 0.0
        for a in range(n):
            if a != i:
                dx = pos[b, a, 0] - pos[b, i, 0]
                dy = pos[b, a, 1] - pos[b, i, 1]
                own -= 1.0 * (math.sqrt(dx * dx + dy * dy) < contact)
        rewards[b, i] = total * (1 - local_ratio) + own * local_ratio


@numba.njit(cache=True, error_model="numpy")
def observe_all(pos, vel, landmarks, obs):
    for b in range(pos.shape[0]):
        _observe(pos, vel, landmarks, b, obs)


def reset_state(seed: int, n_agents: int, n_landmarks: int) -> tuple[np.ndarray, np.ndarray]:
    """The positions of agents and landmarks that mpe2's `reset(seed=seed)` draws: gymnasium's
    generator from the seed, every agent's position in U(-1, 1)^2, then every landmark's."""
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))
    agents = rng.uniform(-1, 1, (n_agents, 2))
    landmarks = rng.uniform(-1, 1, (n_landmarks, 2))
    return agents, landmarks


# ------------------------------------------------------------------------------- the interface


class VecSpreadEnv:
    """B simple_spread environments in numpy arrays, stepped by one kernel call, in forces."""

    def __init__(self, task: Any, num_envs: int | None = None, seed: int = 0) -> None:
        problem = unsupported(task.factory, task.kwargs)
        if problem is not None:
            raise ValueError(problem)
        self.spec = task
        self.num_envs = b = int(num_envs if num_envs is not None else task.num_envs)
        self.n_agents = n = int(task.kwargs.get("N", 3))
        self.agents = list(task.task.agents)
        self.obs_dim = task.obs_dim
        self.layout = task.layout()
        self.events = tuple(task.events)
        self.outcome_names: tuple[str, ...] = ()
        self.local_ratio = float(task.kwargs.get("local_ratio", 0.5))
        self.max_cycles = int(task.kwargs.get("max_cycles", 25))
        bound = float(task.action_map_object().force_bound)
        self.action_dim = 2  # a planar force (fx, fy)
        self.action_low = np.full(2, -bound)
        self.action_high = np.full(2, bound)
        self._seed = int(seed)
        self.pos = np.zeros((b, n, 2))
        self.vel = np.zeros((b, n, 2))
        self.landmarks = np.zeros((b, n, 2))
        self._episodes = np.zeros(b, dtype=np.int64)
        self._steps = np.zeros(b, dtype=np.int64)
        self._happened = np.zeros((len(self.events), b), dtype=bool)
        self._obs = np.zeros((b, n, self.obs_dim))
        self._reset_copies(np.arange(b))

    def _reset_copies(self, copies: np.ndarray) -> None:
        for k in copies.tolist():
            seed = episode_seed(self._seed, k, int(self._episodes[k]))
            self.pos[k], self.landmarks[k] = reset_state(seed, self.n_agents, self.n_agents)
            self.vel[k] = 0.0
            self._episodes[k] += 1
        self._steps[copies] = 0
        self._happened[:, copies] = False
        if copies.size:
            observe_all(self.pos, self.vel, self.landmarks, self._obs)

    def reset(self, seed: int | None = None) -> np.ndarray:
        if seed is not None:
            self._seed = int(seed)
            self._episodes[:] = 0
        self._reset_copies(np.arange(self.num_envs))
        return self._obs.copy()

    def observe(self) -> np.ndarray:
        return self._obs.copy()

    def step(self, forces: np.ndarray, terminate: np.ndarray | None = None) -> StepResult:
        """Apply `forces` (B, n, 2); `terminate` (B,) ends those copies first (see StepResult)."""
        b, n = self.num_envs, self.n_agents
        forces = np.asarray(forces, dtype=np.float64)
        if forces.shape != (b, n, 2):
            raise ValueError(f"actions must have shape {(b, n, 2)}, got {forces.shape}")
        ended = np.zeros(b, dtype=bool) if terminate is None else np.asarray(terminate, bool)
        if ended.shape != (b,):
            raise ValueError(f"terminate must have shape {(b,)}, got {ended.shape}")
        before = self._obs.copy()
        rewards = np.zeros((b, n))
        spread_step(
            self.pos, self.vel, self.landmarks, forces, ~ended, self.local_ratio, self._obs,
            rewards,
        )  # fmt: skip
        stepped = np.flatnonzero(~ended)
        self._steps[stepped] += 1
        outcomes = self.spec.step_outcomes(
            before[stepped], self._obs[stepped], [{} for _ in stepped]
        )
        agent_events = {}
        for e, event in enumerate(self.events):
            flags = np.zeros((b, n), dtype=bool)
            flags[stepped] = outcomes.events[event]
            agent_events[event] = flags
            self._happened[e] |= flags.any(axis=1)
        happened = self._happened.copy()
        success = np.zeros(b, dtype=bool)
        success[stepped] = outcomes.success
        truncated = ~ended & (self._steps >= self.max_cycles)
        done = ended | truncated
        final = self._obs.copy()
        final[ended] = before[ended]
        lengths = self._steps.copy()
        self._reset_copies(np.flatnonzero(done))
        return StepResult(
            observations=self._obs.copy(),
            final_observations=final,
            rewards=rewards,
            done=done,
            success=success & done,
            unsafe={event: happened[e] for e, event in enumerate(self.events)},
            agent_unsafe=agent_events,
            truncated=truncated,
            shield_terminated=ended,
            episode_length=lengths,
        )

    # -- checkpointing ----------------------------------------------------------------------
    def get_state(self) -> dict[str, np.ndarray]:
        return {
            "seed": np.array([self._seed], dtype=np.int64),
            "episodes": self._episodes.copy(),
            "steps": self._steps.copy(),
            "positions": self.pos.copy(),
            "velocities": self.vel.copy(),
            "landmarks": self.landmarks.copy(),
            "happened": self._happened.copy(),
            "observations": self._obs.copy(),
        }

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        episodes = np.asarray(state["episodes"], dtype=np.int64)
        if episodes.shape != (self.num_envs,):
            raise ValueError(f"state has {episodes.shape[0]} copies, this has {self.num_envs}")
        self._seed = int(np.asarray(state["seed"])[0])
        self._episodes[:] = episodes
        self._steps[:] = np.asarray(state["steps"], dtype=np.int64)
        self.pos[:] = state["positions"]
        self.vel[:] = state["velocities"]
        self.landmarks[:] = state["landmarks"]
        self._happened[:] = np.asarray(state["happened"], dtype=bool)
        self._obs[:] = state["observations"]

    def recycle(self, result: StepResult) -> None:
        """A step's result given back; its arrays are fresh every step, so nothing to keep."""

    def close(self) -> None:
        pass


env_kernels.register("mpe_spread")(VecSpreadEnv)
