"""Training throughput benchmarks.

(a) `update_round`: one update round (one gradient step, spec.gradient_steps = 1) of the batched
    learner (dsmarl.learners.MATD3) against the plain per-agent reference
    (dsmarl.learners.reference: one module and one Adam per agent, a Python loop) on the same
    batches, in the same process, interleaved so that load from other processes hits both alike.
    Default shape: batch 1024, 3 agents, obs 15, actions 2, hidden 64x64, 2 torch threads.

FLOPs counted for a round: matrix products only (a multiply-add = 2 FLOPs; elementwise ops, Adam
and clipping are left out). For layer sizes s_0..s_L, one network's forward over B rows costs
F(s) = 2 B sum_l s_l s_(l+1); its backward costs 2 F(s) (weight and input gradients) less the
first layer's input gradient 2 B s_0 s_1 when the input is data. With actor sizes (D, 64, 64, A),
critic sizes (n (D + A), 64, 64, 1), K critics per agent (MADDPG 1, MATD3 2), n agents:

    target actions and target Q:     n F(actor) + n K F(critic)
    critic step:                     n K (3 F(critic) - 2 B s_0 s_1)
    actor step (1 / policy_delay):   n (3 F(actor) - 2 B D h_1) + n 2 F(critic)
                                     (the critic's forward and its input gradient, no weights)

B 1024, n 3, D 15, A 2: F(actor) = 10.6 MFLOP, F(critic) = 15.2 MFLOP; a MADDPG round is
375 MFLOP, a MATD3 round 447 MFLOP. This is the algorithm's work, the same number for both
implementations; the reference does more (its actor step also computes the critics' weight
gradients), part of what batching saves.

(b) `training_loop`: environment-steps per second of the whole training loop (acting, shield,
    environment, replay, update rounds) of a spec (default specs/flocking/ds-maddpg.yaml) at
    --episodes-scale 0.01, so that both phases are timed in their proportions, and the projected
    wall time of the paper-scale run: the spec's episodes x the measured mean episode length /
    the measured environment-steps per second. Episodes grow longer as a policy learns, so the
    projection uses the mean length of a real run when --lengths-from RUN_DIR names one (its
    metrics.csv: env_steps / episodes; several runs: their total steps over their total episodes),
    and the timed run's own otherwise (a lower bound).

Run: python benchmarks/train_throughput.py [--part a|b|both] [--algorithm maddpg|matd3|both]
     [--threads N] [--spec SPEC] [--lengths-from RUN_DIR [RUN_DIR ...]]
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import time

import numpy as np
import torch

from dsmarl.learners import MATD3
from dsmarl.learners.reference import ReferenceMATD3
from dsmarl.spec.learner import LearnerSpec


def round_flops(
    batch: int,
    n: int,
    obs_dim: int,
    action_dim: int,
    hidden: tuple[int, ...],
    twins: int,
    delay: int,
) -> float:
    """The FLOPs of one update round as described in the module docstring."""

    def forward(sizes: list[int]) -> float:
        return 2.0 * batch * sum(a * b for a, b in itertools.pairwise(sizes))

    actor = [obs_dim, *hidden, action_dim]
    critic = [n * (obs_dim + action_dim), *hidden, 1]
    first_critic = 2.0 * batch * critic[0] * critic[1]
    first_actor = 2.0 * batch * actor[0] * actor[1]
    targets = n * forward(actor) + n * twins * forward(critic)
    critics = n * twins * (3 * forward(critic) - first_critic)
    # critic input gradient needs every layer's input gradient, the first one included
    actors = n * (3 * forward(actor) - first_actor) + n * 2 * forward(critic)
    return targets + critics + actors / delay


def _batch(rng: np.random.Generator, size: int, n: int, d: int, a: int) -> dict[str, np.ndarray]:
    return {
        "obs": rng.standard_normal((size, n, d), dtype=np.float32),
        "actions": rng.uniform(-1, 1, (size, n, a)).astype(np.float32),
        "rewards": rng.standard_normal((size, n), dtype=np.float32),
        "next_obs": rng.standard_normal((size, n, d), dtype=np.float32),
        "terminal": rng.random(size) < 0.05,
    }


def _time_rounds(update, batches: list[dict[str, np.ndarray]], warmup: int) -> list[float]:
    for b in batches[:warmup]:
        update(b)
    times = []
    for b in batches[warmup:]:
        start = time.perf_counter()
        update(b)
        times.append(time.perf_counter() - start)
    return times


def update_round(
    algorithm: str = "maddpg",
    batch_size: int = 1024,
    n_agents: int = 3,
    obs_dim: int = 15,
    hidden: tuple[int, ...] = (64, 64),
    repeats: int = 30,
    threads: int = 2,
) -> dict[str, float]:
    """(a): median seconds per update round, batched vs reference, their ratio, GFLOP/s."""
    torch.set_num_threads(threads)
    spec = LearnerSpec(algorithm=algorithm, batch_size=batch_size, hidden_sizes=hidden)
    learner = MATD3(spec, n_agents, obs_dim, seed=0)
    reference = ReferenceMATD3(learner)
    rng = np.random.default_rng(0)
    warmup = 4
    # The same batches for both; a round = sample (excluded) + one gradient step.
    batches = [_batch(rng, batch_size, n_agents, obs_dim, 2) for _ in range(repeats + warmup)]
    # Interleave the two so that machine noise (other processes on shared cores) hits both alike.
    t_batched: list[float] = []
    t_reference: list[float] = []
    for start in range(0, repeats + warmup, 2):
        chunk = batches[start : start + 2]
        t_batched += _time_rounds(learner.update, chunk, 0)
        t_reference += _time_rounds(reference.update, chunk, 0)
    t_b = statistics.median(t_batched[warmup:])
    t_r = statistics.median(t_reference[warmup:])
    best_b, best_r = min(t_batched[warmup:]), min(t_reference[warmup:])
    flops = round_flops(
        batch_size, n_agents, obs_dim, 2, hidden, learner.n_twins, learner.policy_delay
    )
    return {
        "batched_ms": 1e3 * t_b,
        "reference_ms": 1e3 * t_r,
        "ratio": t_r / t_b,
        "mflop_per_round": flops / 1e6,
        "batched_best_ms": 1e3 * best_b,
        "reference_best_ms": 1e3 * best_r,
        "best_ratio": best_r / best_b,
        "batched_gflops": flops / t_b / 1e9,
        "reference_gflops": flops / t_r / 1e9,
    }


def training_loop(
    spec_path: str = "specs/flocking/ds-maddpg.yaml",
    episodes_scale: float = 0.01,
    threads: int = 1,
    lengths_from: list[str] | None = None,
) -> dict[str, float]:
    """(b): environment-steps per second of the training loop and the paper-scale projection."""
    import csv
    import tempfile

    from dsmarl.spec import load_spec
    from dsmarl.training import prepare_spec, train

    full = load_spec(spec_path)
    spec = prepare_spec(spec_path, episodes_scale=episodes_scale)
    with tempfile.TemporaryDirectory() as directory:
        started = time.perf_counter()
        result = train(spec, f"{directory}/run", threads=threads)
        seconds = time.perf_counter() - started
    steps = result["training"]["env_steps"]
    length = steps / result["training"]["episodes"]
    if lengths_from:
        # The mean episode length over the named runs: their steps over their episodes.
        run_steps, run_episodes = 0, 0
        for run in lengths_from:
            with open(f"{run}/metrics.csv", newline="") as file:
                last = list(csv.DictReader(file))[-1]
            run_steps += int(last["env_steps"])
            run_episodes += int(last["episodes"])
        length = run_steps / run_episodes
    steps_per_second = steps / seconds
    paper_steps = full.total_episodes * length
    return {
        "episodes": result["training"]["episodes"],
        "env_steps": steps,
        "seconds": seconds,
        "steps_per_second": steps_per_second,
        "update_rounds": result["training"]["update_rounds"],
        "mean_length": length,
        "paper_episodes": full.total_episodes,
        "projected_minutes": paper_steps / steps_per_second / 60,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=["a", "b", "both"], default="both")
    parser.add_argument("--algorithm", choices=["maddpg", "matd3", "both"], default="both")
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--spec", default="specs/flocking/ds-maddpg.yaml")
    parser.add_argument("--episodes-scale", type=float, default=0.01)
    parser.add_argument(
        "--lengths-from", nargs="+", default=None, help="finished runs' directories (mean length)"
    )
    args = parser.parse_args()
    if args.part in ("a", "both"):
        part_a(args)
    if args.part in ("b", "both"):
        r = training_loop(args.spec, args.episodes_scale, args.threads, args.lengths_from)
        print(
            f"(b) training loop of {args.spec} at --episodes-scale {args.episodes_scale},"
            f" {args.threads} thread(s), including final evaluation and checkpoints:\n"
            f"  {r['episodes']} episodes, {r['env_steps']} env-steps, {r['update_rounds']} update"
            f" rounds in {r['seconds']:.1f} s = {r['steps_per_second']:.0f} env-steps/s\n"
            f"  projected paper-scale run ({r['paper_episodes']} episodes x"
            f" {r['mean_length']:.1f} steps): {r['projected_minutes']:.1f} min"
        )


def part_a(args: argparse.Namespace) -> None:
    algorithms = ["maddpg", "matd3"] if args.algorithm == "both" else [args.algorithm]
    print(
        "(a) one update round (median of rounds), batch 1024, 3 agents, obs 15, hidden 64x64,"
        f" {args.threads} threads"
    )
    for algorithm in algorithms:
        r = update_round(algorithm, repeats=args.repeats, threads=args.threads)
        print(
            f"  {algorithm:6s} batched {r['batched_ms']:6.2f} ms"
            f"  reference {r['reference_ms']:6.2f} ms  ratio {r['ratio']:4.2f}x"
            f"  {r['mflop_per_round']:.0f} MFLOP/round  GFLOP/s batched {r['batched_gflops']:5.1f}"
            f"  reference {r['reference_gflops']:5.1f}"
        )
        print(
            f"  {'':6s} fastest round: batched {r['batched_best_ms']:6.2f} ms"
            f"  reference {r['reference_best_ms']:6.2f} ms  ratio {r['best_ratio']:4.2f}x"
        )


if __name__ == "__main__":
    main()
