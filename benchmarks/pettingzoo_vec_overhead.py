"""What `VecParallelEnv` (training on a PettingZoo task) adds to the raw environments' steps.

On MPE's simple_spread (N = 3, 25 steps, continuous actions), B copies play the same episodes
(the same episode seeds) with the same random forces, stepped

    raw      for each copy: env.step({agent: action}); reset(seed) when its episode ends
    adapter  VecParallelEnv.step(forces): the action map, the copies' steps, the observations
             and rewards stacked into arrays, the outcome function (events, success), resets

and prints (adapter - raw) / raw per vectorised step (aim: <= 0.10).  The raw loop converts
the forces with the same action map, so the ratio is what the adapter itself adds.  Blocks
alternate between the two so that other load on the machine hits both alike; the minimum
over blocks and the median are printed, and the verdict uses the median of each pair of
neighbouring blocks' ratio, which the machine's changing speed moves least.

Run: python benchmarks/pettingzoo_vec_overhead.py [--num-envs 8] [--steps 100] [--repeats 15]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from dsmarl.envs.parallel_vec_env import VecParallelEnv, episode_seed
from dsmarl.spec import load_spec

SPEC = Path(__file__).resolve().parents[1] / "specs" / "mpe-spread" / "maddpg.yaml"


class RawCopies:
    """The baseline: B copies stepped by hand, nothing gathered beyond what a loop needs."""

    def __init__(self, task, num_envs: int) -> None:
        self.envs = [task.make_env() for _ in range(num_envs)]
        self.agents = task.task.agents
        self.to_action = task.action_map_object().to_action
        self.episodes = [0] * num_envs
        for k, env in enumerate(self.envs):
            env.reset(seed=episode_seed(0, k, 0))
            self.episodes[k] = 1

    def step(self, forces: np.ndarray) -> None:
        actions = self.to_action(forces).astype(np.float32)
        for k, env in enumerate(self.envs):
            _, _, _, truncations, _ = env.step(dict(zip(self.agents, actions[k], strict=True)))
            if any(truncations.values()):
                env.reset(seed=episode_seed(0, k, self.episodes[k]))
                self.episodes[k] += 1


def _time(env, plan: list[np.ndarray]) -> float:
    start = time.thread_time()
    for forces in plan:
        env.step(forces)
    return (time.thread_time() - start) / len(plan)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=8, help="copies B (the specs' 8)")
    parser.add_argument("--steps", type=int, default=100, help="vectorised steps per block")
    parser.add_argument("--repeats", type=int, default=15, help="blocks of each kind")
    args = parser.parse_args()

    task = load_spec(SPEC).env
    rng = np.random.default_rng(0)
    plan = [rng.uniform(-1, 1, (args.num_envs, 3, 2)) for _ in range(args.steps)]
    adapter = VecParallelEnv(task, num_envs=args.num_envs, seed=0)
    raw = RawCopies(task, args.num_envs)
    _time(adapter, plan[:10]), _time(raw, plan[:10])  # warm-up: imports, kernels, allocations
    times_raw, times_adapter = [], []
    for _ in range(args.repeats):
        times_raw.append(_time(raw, plan))
        times_adapter.append(_time(adapter, plan))
    print(
        f"MPE simple_spread N=3, B={args.num_envs} copies, {args.repeats} x {args.steps}-step "
        "blocks, alternating, CPU time per vectorised step (min / median)"
    )
    for name, pick in (("min", min), ("median", statistics.median)):
        t_raw, t_adapter = pick(times_raw), pick(times_adapter)
        value = (t_adapter - t_raw) / t_raw
        print(
            f"  {name:6s} raw {t_raw * 1e6:8.1f} us  adapter {t_adapter * 1e6:8.1f} us  "
            f"(adapter - raw) / raw = {value:.3f}"
        )
    # Each raw block and the adapter block after it ran under the same load: their ratio, the
    # median over the pairs, is the estimate least moved by the machine's changing speed.
    paired = statistics.median(
        (t_adapter - t_raw) / t_raw
        for t_raw, t_adapter in zip(times_raw, times_adapter, strict=True)
    )
    print(f"  paired (median of the {args.repeats} blocks' ratios) = {paired:.3f}")
    print(
        f"adapter overhead (paired) {paired:.3f}, aim <= 0.10: {'OK' if paired <= 0.10 else 'ABOVE'}"
    )


if __name__ == "__main__":
    main()
