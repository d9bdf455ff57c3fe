"""simple_spread on the numba kernel against mpe2 through the adapter, and against VMAS's and
JaxMARL's simple_spread on the CPU where they are installed (the bench extra).

    steps   environment steps per second (one step = every copy, all agents) of B copies with
            the same random forces: VecSpreadEnv (one kernel call) against VecParallelEnv (B
            mpe2 environments stepped one by one), alternating blocks in this process; VMAS's
            "simple_spread" (torch, batched over B) and JaxMARL's "MPE_simple_spread_v3" (jax,
            jit-compiled and vmapped over B) timed the same way when they import
    run     a whole MADDPG training run of the same episodes on either path (specs/mpe-spread/
            maddpg.yaml at --run-episodes, the learner's warm-up scaled with it), alternating,
            CPU time of this process: what the kernel buys a training run (aim: 5x or more)

Ratios come from neighbouring blocks (this machine's speed drifts between blocks); the printed
figure is the median of the pairs' ratios. CPU time of this process, one torch thread.

Run: python benchmarks/mpe_spread_kernel.py [--num-envs 8] [--steps 200] [--repeats 7]
     [--run-episodes 400] [--run-repeats 3] [--skip-run]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from dsmarl.envs.mpe.spread_kernel import VecSpreadEnv
from dsmarl.envs.parallel_vec_env import VecParallelEnv
from dsmarl.spec import load_spec

SPEC = Path(__file__).resolve().parents[1] / "specs" / "mpe-spread" / "maddpg.yaml"


def _per_step(step, plan) -> float:
    # process CPU time: JAX computes on threads of its own, which a thread clock would miss
    start = time.process_time()
    for forces in plan:
        step(forces)
    return (time.process_time() - start) / len(plan)


def _vmas_step(num_envs: int):
    try:
        import vmas
    except ImportError:
        return None
    env = vmas.make_env(
        "simple_spread", num_envs=num_envs, device="cpu", continuous_actions=True, n_agents=3,
        max_steps=25,
    )  # fmt: skip
    env.reset()

    def step(forces: np.ndarray) -> None:
        actions = [torch.as_tensor(forces[:, i], dtype=torch.float32) for i in range(3)]
        _, _, dones, _ = env.step(actions)
        if bool(dones.any()):
            env.reset()

    return step


def _jaxmarl_step(num_envs: int):
    try:
        import jax
        import jaxmarl
    except ImportError:
        return None
    env = jaxmarl.make("MPE_simple_spread_v3", continuous_actions=True)
    keys = jax.random.split(jax.random.PRNGKey(0), num_envs)
    _, state = jax.vmap(env.reset)(keys)
    step_all = jax.jit(jax.vmap(env.step))  # with its automatic reset, as the kernel resets
    agents = env.agents
    box = {"state": state}

    def step(forces: np.ndarray) -> None:
        # JaxMARL's continuous action is MPE's 5 entries, as mpe2's
        pushes = np.zeros((num_envs, 3, 5), dtype=np.float32)
        pushes[..., 1] = np.maximum(-forces[..., 0], 0)
        pushes[..., 2] = np.maximum(forces[..., 0], 0)
        pushes[..., 3] = np.maximum(-forces[..., 1], 0)
        pushes[..., 4] = np.maximum(forces[..., 1], 0)
        actions = {a: pushes[:, i] for i, a in enumerate(agents)}
        _, box["state"], _, _, _ = step_all(keys, box["state"], actions)
        jax.block_until_ready(box["state"])

    step(np.zeros((num_envs, 3, 2)))  # compile before timing
    return step


def bench_steps(num_envs: int, steps: int, repeats: int) -> None:
    task = load_spec(SPEC).env
    rng = np.random.default_rng(0)
    plan = [rng.uniform(-1, 1, (num_envs, 3, 2)) for _ in range(steps)]
    kernel = VecSpreadEnv(task, num_envs=num_envs).step
    adapter = VecParallelEnv(task, num_envs=num_envs).step
    others = {"VMAS": _vmas_step(num_envs), "JaxMARL": _jaxmarl_step(num_envs)}
    times: dict[str, list[float]] = {"kernel": [], "mpe2 adapter": []}
    times.update({name: [] for name, step in others.items() if step is not None})
    for _ in range(repeats):
        times["kernel"].append(_per_step(kernel, plan))
        times["mpe2 adapter"].append(_per_step(adapter, plan[: max(steps // 10, 20)]))
        for name, step in others.items():
            if step is not None:
                times[name].append(_per_step(step, plan))
    print(f"environment steps per second, {num_envs} copies of simple_spread (N = 3), CPU time:")
    for name, values in times.items():
        ratios = [b / k for k, b in zip(times["kernel"], values, strict=True)]
        print(
            f"  {name:13s} {1 / statistics.median(values):10.0f} steps/s   "
            f"(its time per step / the kernel's: {statistics.median(ratios):6.2f})"
        )
    for name, step in others.items():
        if step is None:
            print(f"  {name:13s} not installed (pip install -e '.[bench]')")


def _train_cpu_seconds(kernel: bool, episodes: int) -> float:
    from dsmarl.training.trainer import Trainer

    spec = load_spec(SPEC)
    env = spec.env.model_copy(update={"kernel": "mpe_spread" if kernel else None})
    learner = spec.learner.model_copy(update={"warmup": min(spec.learner.warmup, 10 * 25 * 8)})
    schedule = [spec.schedule[0].model_copy(update={"episodes": episodes})]
    spec = spec.model_copy(update={"env": env, "learner": learner, "schedule": schedule})
    start = time.process_time()
    trainer = Trainer(spec)
    while not trainer.finished:
        trainer.step()
    return time.process_time() - start


def bench_run(episodes: int, repeats: int) -> None:
    pairs = []
    for _ in range(repeats):
        kernel = _train_cpu_seconds(True, episodes)
        adapter = _train_cpu_seconds(False, episodes)
        pairs.append((kernel, adapter))
    ratio = statistics.median(a / k for k, a in pairs)
    kernel_s = statistics.median(k for k, _ in pairs)
    adapter_s = statistics.median(a for _, a in pairs)
    print(
        f"a MADDPG run of {episodes} episodes (specs/mpe-spread/maddpg.yaml's learner): "
        f"{kernel_s:.1f} s on the kernel, {adapter_s:.1f} s through mpe2, ratio {ratio:.2f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--num-envs", type=int, default=8)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--run-episodes", type=int, default=400)
    parser.add_argument("--run-repeats", type=int, default=3)
    parser.add_argument("--skip-run", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    bench_steps(args.num_envs, args.steps, args.repeats)
    if not args.skip_run:
        bench_run(args.run_episodes, args.run_repeats)


if __name__ == "__main__":
    main()
