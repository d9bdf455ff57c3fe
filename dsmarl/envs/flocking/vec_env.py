"""`VecFlockingEnv`: B flocking environments held in numpy arrays, stepped by numba kernels."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from dsmarl.core.layout import ObservationLayout
from dsmarl.envs.flocking import kernels as K
from dsmarl.envs.flocking.rng import stream_states
from dsmarl.envs.step_result import StepResult
from dsmarl.spec.env import FLOCKING_EVENTS, EnvSpec

# Below this many environments the serial kernel runs: a prange launch costs ~10-20 us, which is
# small beside the ~80 us of 256 environments on one core (~300 ns each) but not beside 64.
PARALLEL_MIN_ENVS = 256
# Environments per parallel work item: big enough to amortise the call, small enough to balance.
CHUNK = 64

# Output arrays handed back with `recycle(result)`, kept for reuse: fresh arrays each step cost
# ~700 page faults per step at B = 4096 (half the step's time, measured). Ownership is explicit:
# a result's arrays are the caller's until it recycles them, so a result a caller keeps never
# changes, and a caller that never recycles simply gets fresh arrays.
_POOL_SIZE = 4

_STATE_KEYS = (
    "positions",
    "velocities",
    "obstacle_centers",
    "obstacle_radii",
    "target",
    "steps",
    "rng",
)


class VecFlockingEnv:
    """B independent flocking navigation environments (design §2), stepped together.

    Its unsafety events are `col` (an agent's disc overlaps an obstacle) and `cross` (two
    agents' discs overlap); leaving the arena (`out_of_arena`) is an end of its own, a failure
    but not an unsafety.

    `env_options` are EnvSpec fields (unknown keys raise pydantic's ValidationError, a
    ValueError). All numbers are float64 (observations included): float32 was not measured to be
    faster, and float64 keeps the shield's metrics exactly comparable to the collision tests.

    Each environment ends its episode on success, a real collision (`col` or `cross`, a crash),
    leaving the arena, or the time limit (a truncation), and is reset inside the step kernel.
    Environment k draws from its own random stream derived from (seed, k), so what it does does
    not depend on B.  Actions are forces, clipped to [-max_force, max_force] per component.

    Parallelism: numba's thread count is the caller's choice (`numba.set_num_threads`); with one
    thread, or fewer than PARALLEL_MIN_ENVS environments, the serial kernel runs.
    """

    def __init__(self, num_envs: int, seed: int = 0, **env_options: Any) -> None:
        spec = EnvSpec(num_envs=num_envs, **env_options)
        self._setup(spec, seed)

    @classmethod
    def from_spec(cls, env_spec: EnvSpec, seed: int = 0) -> VecFlockingEnv:
        env = cls.__new__(cls)
        env._setup(env_spec, seed)
        return env

    events = FLOCKING_EVENTS
    outcome_names = ("out_of_arena",)

    def _setup(self, spec: EnvSpec, seed: int) -> None:
        self.spec = spec
        self.num_envs = b = spec.num_envs
        self.n_agents = n = spec.n_agents
        self.layout = ObservationLayout.for_task(n, spec.n_rays)
        self.obs_dim = self.layout.obs_dim
        self.action_dim = 2  # a planar force (fx, fy)
        self.action_low = np.full(2, -spec.max_force)
        self.action_high = np.full(2, spec.max_force)
        self._params = K.pack_params(spec)
        # A writable copy: the layout's array is read-only, which numba types differently.
        self._directions = np.array(self.layout.ray_directions, dtype=np.float64)
        m = spec.n_obstacles
        self._pos = np.zeros((b, n, 2))
        self._vel = np.zeros((b, n, 2))
        self._centers = np.zeros((b, m, 2))
        self._radii = np.zeros((b, m))
        self._target = np.zeros((b, 2))
        self._steps = np.zeros(b, dtype=np.int64)
        self._rng = stream_states(seed, 0, b)
        self._no_terminate = np.zeros(b, dtype=np.bool_)
        self._all = np.ones(b, dtype=np.bool_)
        self._pool: list[tuple[np.ndarray, ...]] = []  # recycled output sets
        self._state_arrays = (
            self._pos,
            self._vel,
            self._centers,
            self._radii,
            self._target,
            self._steps,
            self._rng,
        )
        # Episodes exist from construction on, so observe() and step() work before reset().
        self._reset_observe(self._all)

    # ----------------------------------------------------------------------------- stepping
    def _parallel(self) -> bool:
        return self.num_envs >= PARALLEL_MIN_ENVS and numba.get_num_threads() > 1

    def _reset_observe(self, mask: np.ndarray) -> np.ndarray:
        out = np.empty((self.num_envs, self.n_agents, self.obs_dim))
        args = (mask, *self._state_arrays, self._params, self._directions, out)
        if self._parallel():
            K.reset_parallel(*args, CHUNK)
        else:
            K.reset_range(0, self.num_envs, *args)
        return out

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Start a new episode in every environment; (B, n, D) observations.

        With a seed, every environment's stream is re-derived from (seed, k) first; without one,
        the streams continue.
        """
        if seed is not None:
            self._rng[:] = stream_states(seed, 0, self.num_envs)
        return self._reset_observe(self._all)

    def observe(self) -> np.ndarray:
        """The current (B, n, D) observations, without changing anything."""
        return self._reset_observe(self._no_terminate)

    def step(self, actions: np.ndarray, terminate: np.ndarray | None = None) -> StepResult:
        """Apply forces `actions` (B, n, 2); `terminate` (B,) bool ends those environments first.

        See StepResult for what finished environments return.
        """
        b, n = self.num_envs, self.n_agents
        actions = np.ascontiguousarray(actions, dtype=np.float64)
        if actions.shape != (b, n, 2):
            raise ValueError(f"actions must have shape {(b, n, 2)}, got {actions.shape}")
        if terminate is None:
            terminate = self._no_terminate
        else:
            terminate = np.ascontiguousarray(terminate, dtype=np.bool_)
            if terminate.shape != (b,):
                raise ValueError(f"terminate must have shape {(b,)}, got {terminate.shape}")
        obs, final, rewards, flags, lengths = self._buffers()
        args = (
            *self._state_arrays, self._params, self._directions,
            actions, terminate, obs, final, rewards, flags, lengths,
        )  # fmt: skip
        if self._parallel():
            K.step_parallel(*args, CHUNK)
        else:
            K.step_range(0, b, *args)
        return StepResult(
            observations=obs,
            final_observations=final,
            rewards=rewards,
            done=flags[K.F_DONE],
            success=flags[K.F_SUCCESS],
            unsafe={"col": flags[K.F_COL], "cross": flags[K.F_CROSS]},
            agent_unsafe={
                "col": flags[K.N_FLAGS : K.N_FLAGS + n].T,
                "cross": flags[K.N_FLAGS + n :].T,
            },
            truncated=flags[K.F_TRUNC],
            shield_terminated=flags[K.F_SHIELD],
            episode_length=lengths,
            outcomes={"out_of_arena": flags[K.F_OUT]},
        )

    def _buffers(self) -> tuple[np.ndarray, ...]:
        """Output arrays for one step: a recycled set, or a fresh one."""
        if self._pool:
            return self._pool.pop()
        return self._buffers_like()

    def _buffers_like(self) -> tuple[np.ndarray, ...]:
        return tuple(np.empty(shape, dtype=dtype) for shape, dtype in self._output_layout())

    def _output_layout(self) -> tuple[tuple[tuple[int, ...], type], ...]:
        b, n, d = self.num_envs, self.n_agents, self.obs_dim
        return (
            ((b, n, d), np.float64),
            ((b, n, d), np.float64),
            ((b, n), np.float64),
            ((K.N_FLAGS + 2 * n, b), np.bool_),
            ((b,), np.int64),
        )

    def recycle(self, result: StepResult) -> None:
        """Give a step's result back: its arrays (and every view of them) may be overwritten by
        a later step. A caller that never recycles gets fresh arrays every step."""
        flags = result.done.base  # the flag rows are views of one array
        buffers = (
            result.observations, result.final_observations, result.rewards, flags,
            result.episode_length,
        )  # fmt: skip
        if len(self._pool) < _POOL_SIZE and all(
            a is not None and a.base is None and a.shape == shape and a.dtype == dtype
            for a, (shape, dtype) in zip(buffers, self._output_layout(), strict=True)
        ):
            self._pool.append(buffers)

    # ------------------------------------------------------------------------ checkpointing
    def get_state(self) -> dict[str, np.ndarray]:
        """Everything that determines the future, as plain numpy copies (for checkpoints)."""
        return {
            key: array.copy() for key, array in zip(_STATE_KEYS, self._state_arrays, strict=True)
        }

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Restore a `get_state()` dict exactly (same spec and num_envs)."""
        missing = set(_STATE_KEYS) - set(state)
        if missing:
            raise KeyError(f"state lacks {sorted(missing)}")
        for key, array in zip(_STATE_KEYS, self._state_arrays, strict=True):
            value = np.asarray(state[key])
            if value.shape != array.shape:
                raise ValueError(f"state[{key!r}] has shape {value.shape}, expected {array.shape}")
            array[...] = value

    # ---------------------------------------------------------------------------- read-only
    @property
    def positions(self) -> np.ndarray:
        return self._pos

    @property
    def velocities(self) -> np.ndarray:
        return self._vel

    @property
    def obstacle_centers(self) -> np.ndarray:
        return self._centers

    @property
    def obstacle_radii(self) -> np.ndarray:
        return self._radii

    @property
    def target(self) -> np.ndarray:
        return self._target

    @property
    def steps(self) -> np.ndarray:
        return self._steps
