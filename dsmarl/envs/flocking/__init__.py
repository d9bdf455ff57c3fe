"""The flocking navigation task (design §2): numba-vectorized environments and adapters.

    env = VecFlockingEnv(num_envs=1024, seed=0)      # EnvSpec fields as keyword options
    obs = env.reset()                                 # (B, n_agents, obs_dim) float64
    result = env.step(actions)                        # actions (B, n_agents, 2); see StepResult

The observation layout is `env.layout` (dsmarl.core.layout.ObservationLayout). The PettingZoo
adapter (`FlockingParallelEnv`, `parallel_env`) is imported on first use: it needs pettingzoo
and gymnasium, which dsmarl itself does not.
"""

from dsmarl.envs.flocking.rays import ray_circle_distances
from dsmarl.envs.flocking.render import render_frame, render_gif
from dsmarl.envs.flocking.scripted import random_policy, scripted_policy
from dsmarl.envs.flocking.vec_env import StepResult, VecFlockingEnv

__all__ = [
    "FlockingParallelEnv",
    "StepResult",
    "VecFlockingEnv",
    "parallel_env",
    "random_policy",
    "ray_circle_distances",
    "render_frame",
    "render_gif",
    "scripted_policy",
]


def __getattr__(name: str):
    if name in ("FlockingParallelEnv", "parallel_env"):
        from dsmarl.envs.flocking import pettingzoo_env

        return getattr(pettingzoo_env, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
