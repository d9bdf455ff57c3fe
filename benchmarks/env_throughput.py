"""Environment throughput: dsmarl's flocking task against VMAS's `flocking` scenario, on the CPU.

    python benchmarks/env_throughput.py [--batch-sizes 1 64 1024 4096] [--threads N] [--no-vmas]

Both run in this process, alternately (the best of --rounds rounds each, so that load from other
processes penalises neither more), with the same thread count (default: the free cores, i.e. the
cores this process may use less the 1-minute load average, at least 1): 3 agents, 5 obstacles,
7 rangefinder / lidar rays, continuous actions, random forces (a pool of pre-drawn batches, so
drawing them is not timed). dsmarl's own default is 4
obstacles; 5 here match VMAS. Printed: environment-steps per second of both, the ratio, and
dsmarl's time per environment-step against an arithmetic floor.

The floor: what one environment-step must compute at least (n = 3 agents, M = 5 obstacles,
K = 7 rays), counting +, -, *, compare, min/max as one flop each:

    dynamics, per agent: force clip 4, velocity update 4, speed^2 3 + compare 1,
        position 4, distance to target before and after 9 (+ 2 sqrt), progress 1,
        inside-target and arena tests 5                                         ~ 31 x 3 =  93
    obstacle collisions: per agent-obstacle pair 8                         8 x 3 x 5 = 120
    agent pairs: offset 2, d^2 3, compare 1, |d - 0.6| + sum 3 (+ 1 sqrt)      9 x 3 =  27
    reward and flags                                                                  ~  10
    observation, per agent: target and other offsets 6, velocity copy 0,
        per obstacle the cull test 10 (offset 2, d^2 3, r^2 1, reach 2, 2 compares)
                                                                    (6 + 10 x 5) x 3 = 168
    total                                                                 ~ 418 flops + 9 sqrt

Ray-circle tests of in-reach obstacles (10 flops + 1 sqrt each, up to K x M x n = 105) come on
top when obstacles are near; the floor counts none. At 2 scalar flops per cycle (two FP ports,
no SIMD: the per-environment code is branchy) and 5 cycles per double sqrt (reciprocal
throughput on current x86 cores), that is 418 / 2 + 9 x 5 = 254 cycles per environment-step on
one core: ~127 ns at 2.0 GHz (the clock is read from /proc/cpuinfo); T threads divide it by T.
Memory is a second floor: ~1.1 kB read and written per environment-step (state 35 doubles,
actions 6, two observations 90, rewards 3, flags and length), ~110 ns per core at 10 GB/s once
B x 1.1 kB outgrows the caches (B = 4096: 4.5 MB).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

FLOPS_PER_STEP = 418
SQRT_PER_STEP = 9
CYCLES_PER_SQRT = 5
FLOPS_PER_CYCLE = 2


def clock_ghz() -> float:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("cpu MHz"):
                    return float(line.split(":")[1]) / 1000.0
    except OSError:
        pass
    return 3.0


def free_cores() -> int:
    """Cores this process may use, less those other processes keep busy (1-minute load)."""
    cores = len(os.sched_getaffinity(0))
    return max(1, min(cores, round(cores - os.getloadavg()[0])))


def floor_ns(threads: int) -> float:
    cycles = FLOPS_PER_STEP / FLOPS_PER_CYCLE + SQRT_PER_STEP * CYCLES_PER_SQRT
    return cycles / clock_ghz() / threads


def timed(step, seconds: float) -> float:
    """Calls per second of `step(i)` after a warm-up, over at least `seconds` and 5 calls."""
    for i in range(3):
        step(i)
    n, start = 0, time.perf_counter()
    while True:
        step(n)
        n += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds and n >= 5:
            return n / elapsed


def bench_dsmarl(b: int, seconds: float) -> float:
    from dsmarl.envs.flocking import VecFlockingEnv

    env = VecFlockingEnv(b, seed=0, n_obstacles=5)
    rng = np.random.default_rng(0)
    pool = [rng.uniform(-1.0, 1.0, (b, env.n_agents, 2)) for _ in range(8)]
    return timed(lambda i: env.recycle(env.step(pool[i % 8])), seconds) * b


def bench_vmas(b: int, seconds: float) -> float:
    import torch
    import vmas

    env = vmas.make_env(
        scenario="flocking", num_envs=b, device="cpu", continuous_actions=True, seed=0,
        n_agents=3, n_obstacles=5, n_lidar_rays=7,
    )  # fmt: skip
    env.reset()
    gen = torch.Generator().manual_seed(0)
    pool = [[torch.rand(b, 2, generator=gen) * 2 - 1 for _ in env.agents] for _ in range(8)]
    with torch.no_grad():
        return timed(lambda i: env.recycle(env.step(pool[i % 8])), seconds) * b


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--threads", type=int, default=None, help="default: free cores")
    parser.add_argument("--seconds", type=float, default=0.5, help="per measurement")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds; best is kept")
    parser.add_argument("--no-vmas", action="store_true", help="time dsmarl only")
    args = parser.parse_args()
    # Oversubscribed threads make both sides' parallel regions wait on descheduled workers.
    args.threads = args.threads or free_cores()

    import numba

    numba.set_num_threads(args.threads)
    have_vmas = not args.no_vmas
    if have_vmas:
        try:
            import torch

            torch.set_num_threads(args.threads)
            import vmas  # noqa: F401
        except ImportError:
            print("vmas is not installed (pip install 'dsmarl[bench]'): timing dsmarl only")
            have_vmas = False

    print(f"threads {args.threads}, clock {clock_ghz():.2f} GHz, floor {floor_ns(args.threads):.0f}"
          " ns per environment-step (see the docstring)")  # fmt: skip
    header = f"{'B':>6} {'dsmarl steps/s':>15} {'VMAS steps/s':>13} {'ratio':>8} {'ns/step':>8}"
    print(header)
    print("-" * len(header))
    for b in args.batch_sizes:
        # Alternate the two and keep each one's best round, so that load from other processes
        # on a shared machine penalises neither side more than the other.
        ours = theirs = 0.0
        for _ in range(args.rounds):
            ours = max(ours, bench_dsmarl(b, args.seconds))
            if have_vmas:
                theirs = max(theirs, bench_vmas(b, args.seconds))
        theirs = theirs if have_vmas else float("nan")
        ratio = ours / theirs if have_vmas else float("nan")
        print(f"{b:>6} {ours:>15,.0f} {theirs:>13,.0f} {ratio:>7.0f}x {1e9 / ours:>8.0f}")


if __name__ == "__main__":
    main()
