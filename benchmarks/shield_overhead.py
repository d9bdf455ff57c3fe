"""Cost of the dynamic shield in `intervene` mode beside a bare environment step.

For B environments (default 1024) of the flocking task with default options it times, on the
same random actions:

    bare      env.step(actions)
    shielded  decision = shield.apply(obs, actions, thresholds, "intervene");
              env.step(decision.actions)

and prints (shielded - bare) / bare, the shield's share of a step (target: <= 0.30), once at
the paper's initial thresholds (0.8 / 0.5: nearly every agent is overridden, so the backup
runs everywhere, the worst case) and once at thresholds near the collision distances (0.15 /
0.25, where few agents are overridden). Short blocks of steps alternate between the two so that
other load on the machine hits both alike; the minimum over blocks is the least-disturbed
estimate (the verdict uses it), the median is printed beside it.

Run: python benchmarks/shield_overhead.py [--num-envs 1024] [--steps 20] [--repeats 30]
         [--threads 1] [--clock cpu|wall]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numba
import numpy as np

from dsmarl.envs.flocking import VecFlockingEnv
from dsmarl.shield import DynamicShield
from dsmarl.spec import EnvSpec, ShieldSpec

_clock = time.perf_counter


def _time_bare(env: VecFlockingEnv, actions: list[np.ndarray], steps: int) -> float:
    start = _clock()
    for t in range(steps):
        env.step(actions[t % len(actions)])
    return (_clock() - start) / steps


def _time_shielded(
    env: VecFlockingEnv,
    shield: DynamicShield,
    actions: list[np.ndarray],
    thresholds: np.ndarray,
    steps: int,
) -> float:
    obs = env.observe()
    start = _clock()
    for t in range(steps):
        decision = shield.apply(obs, actions[t % len(actions)], thresholds, "intervene")
        obs = env.step(decision.actions).observations
    return (_clock() - start) / steps


def _time_apply(
    env: VecFlockingEnv,
    shield: DynamicShield,
    actions: list[np.ndarray],
    thresholds: np.ndarray,
    steps: int,
) -> tuple[float, float]:
    obs = env.observe()
    start = _clock()
    for t in range(steps):
        decision = shield.apply(obs, actions[t % len(actions)], thresholds, "intervene")
    elapsed = (_clock() - start) / steps
    return elapsed, float(decision.overridden.mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--threads", type=int, default=1, help="numba threads (default 1)")
    parser.add_argument(
        "--clock",
        choices=("cpu", "wall"),
        default=None,
        help="cpu: this thread's CPU time (default with 1 thread: robust on a shared machine, "
        "where wall time counts other processes' turns); wall: elapsed time (default otherwise)",
    )
    args = parser.parse_args()
    numba.set_num_threads(args.threads)
    global _clock
    clock = args.clock or ("cpu" if args.threads == 1 else "wall")
    _clock = time.thread_time if clock == "cpu" else time.perf_counter

    env_spec = EnvSpec()
    env = VecFlockingEnv(args.num_envs, seed=0)
    shield = DynamicShield.from_spec(ShieldSpec(), env_spec)
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1, 1, (args.num_envs, env.n_agents, 2)) for _ in range(16)]
    cases = {
        "initial thresholds (0.8, 0.5)": np.array([0.8, 0.5]),
        "settled thresholds (0.15, 0.25)": np.array([0.15, 0.25]),
    }
    # Warm-up: compile every kernel (numba caches them on disk for the next run).
    for th in cases.values():
        _time_shielded(env, shield, actions, th, 5)
    _time_bare(env, actions, 5)

    print(
        f"B = {args.num_envs}, {env.n_agents} agents, numba threads {numba.get_num_threads()}, "
        f"{args.repeats} x {args.steps}-step blocks, alternating, {clock} time "
        "(min / median per step)"
    )
    worst = 0.0
    for label, th in cases.items():
        bare, shielded, apply_only, override = [], [], [], []
        for _ in range(args.repeats):
            bare.append(_time_bare(env, actions, args.steps))
            shielded.append(_time_shielded(env, shield, actions, th, args.steps))
            elapsed, rate = _time_apply(env, shield, actions, th, args.steps)
            apply_only.append(elapsed)
            override.append(rate)
        print(f"{label}: {statistics.mean(override):.1%} of agents overridden")
        for name, pick in (("min", min), ("median", statistics.median)):
            t_bare, t_shielded, t_apply = pick(bare), pick(shielded), pick(apply_only)
            ratio = (t_shielded - t_bare) / t_bare
            if name == "min":
                worst = max(worst, ratio)
            print(
                f"  {name:6s} bare {t_bare * 1e6:7.1f} us  shielded {t_shielded * 1e6:7.1f} us  "
                f"apply {t_apply * 1e6:6.1f} us  (shielded - bare) / bare = {ratio:.3f}  "
                f"apply / bare = {t_apply / t_bare:.3f}"
            )
    verdict = "OK" if worst <= 0.30 else "ABOVE TARGET"
    print(f"overhead ratio (min estimates, worst case) {worst:.3f}, target <= 0.30: {verdict}")


if __name__ == "__main__":
    main()
