"""Cost of the dynamic shield in `intervene` mode beside a bare environment step.

For B environments (default 1024) of the flocking task with default options it times, on the
same random actions:

    bare      env.step(actions)
    shielded  decision = shield.apply(obs, actions, thresholds, "intervene");
              env.step(decision.actions)

and prints (shielded - bare) / bare, the shield's share of a step (target: <= 0.30), once at
the paper's initial thresholds (0.8 / 0.5: nearly every agent is overridden, so the backup
runs everywhere, the worst case) and once at thresholds near the collision distances (0.15 /
0.25, where few agents are overridden). Median over repeats, interleaved so that other load on
the machine hits both alike.

Run: python benchmarks/shield_overhead.py [--num-envs 1024] [--steps 200] [--repeats 7]
         [--threads N]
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


def _time_bare(env: VecFlockingEnv, actions: list[np.ndarray], steps: int) -> float:
    start = time.perf_counter()
    for t in range(steps):
        env.step(actions[t % len(actions)])
    return (time.perf_counter() - start) / steps


def _time_shielded(
    env: VecFlockingEnv,
    shield: DynamicShield,
    actions: list[np.ndarray],
    thresholds: np.ndarray,
    steps: int,
) -> tuple[float, float]:
    obs = env.observe()
    overridden = 0
    start = time.perf_counter()
    for t in range(steps):
        decision = shield.apply(obs, actions[t % len(actions)], thresholds, "intervene")
        obs = env.step(decision.actions).observations
        overridden += int(decision.overridden.sum())
    elapsed = (time.perf_counter() - start) / steps
    return elapsed, overridden / (steps * obs.shape[0] * obs.shape[1])


def _time_apply(
    env: VecFlockingEnv,
    shield: DynamicShield,
    actions: list[np.ndarray],
    thresholds: np.ndarray,
    steps: int,
) -> float:
    obs = env.observe()
    start = time.perf_counter()
    for t in range(steps):
        shield.apply(obs, actions[t % len(actions)], thresholds, "intervene")
    return (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--threads", type=int, default=None, help="numba threads (default: all)")
    args = parser.parse_args()
    if args.threads:
        numba.set_num_threads(args.threads)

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
        f"{args.steps} steps x {args.repeats} repeats (median)"
    )
    worst = 0.0
    for label, th in cases.items():
        bare, shielded, apply_only, rates = [], [], [], []
        for _ in range(args.repeats):
            bare.append(_time_bare(env, actions, args.steps))
            elapsed, rate = _time_shielded(env, shield, actions, th, args.steps)
            shielded.append(elapsed)
            rates.append(rate)
            apply_only.append(_time_apply(env, shield, actions, th, args.steps))
        t_bare = statistics.median(bare)
        t_shielded = statistics.median(shielded)
        t_apply = statistics.median(apply_only)
        ratio = (t_shielded - t_bare) / t_bare
        worst = max(worst, ratio)
        print(
            f"{label}: bare step {t_bare * 1e6:8.1f} us, shielded step {t_shielded * 1e6:8.1f} us, "
            f"apply alone {t_apply * 1e6:7.1f} us, overridden {statistics.mean(rates):.0%} of agents"
        )
        print(f"  shield overhead ratio (shielded - bare) / bare = {ratio:.3f}")
        print(f"  apply alone / bare step = {t_apply / t_bare:.3f}")
    verdict = "OK" if worst <= 0.30 else "ABOVE TARGET"
    print(f"worst overhead ratio {worst:.3f} (target <= 0.30): {verdict}")


if __name__ == "__main__":
    main()
