"""Environments: the flocking navigation task of the paper (`dsmarl.envs.flocking`), any
PettingZoo ParallelEnv as a task (`dsmarl.envs.parallel_vec_env`) and MPE's simple_spread as one
(`dsmarl.envs.mpe`, a spec plugin; design §15).

    env = make_vec_env(spec.env, seed=spec.seed)   # what the trainer and the evaluation step
"""

from __future__ import annotations

from typing import Any


def make_vec_env(env_spec: Any, seed: int = 0, num_envs: int | None = None) -> Any:
    """The vectorised environment of a spec's `env`: `VecFlockingEnv` for the flocking task;
    for a PettingZoo task its registered kernel (`env.kernel`), or `VecParallelEnv` (B copies
    stepped one by one); `num_envs` overrides the spec's B."""
    if num_envs is not None:
        env_spec = env_spec.model_copy(update={"num_envs": num_envs})
    if getattr(env_spec, "kind", "flocking") == "flocking":
        from dsmarl.envs.flocking import VecFlockingEnv

        return VecFlockingEnv.from_spec(env_spec, seed=seed)
    if getattr(env_spec, "kernel", None) is not None:
        from dsmarl.core.registry import env_kernels

        return env_kernels.get(env_spec.kernel)(env_spec, seed=seed)
    from dsmarl.envs.parallel_vec_env import VecParallelEnv

    return VecParallelEnv(env_spec, seed=seed)
