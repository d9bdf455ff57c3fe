"""What `ShieldedParallelEnv` adds to a raw PettingZoo environment's step time (design §15).

On MPE's simple_spread (N = 3, 25 steps, continuous actions) it plays the same episodes (same
seeds) with the same random actions

    raw       env.step(actions)
    shielded  ShieldedParallelEnv(env, specs/mpe-spread/ds-maddpg.yaml).step(actions)

and prints (shielded - raw) / raw per step (target: <= 0.10), in intervene mode at the spec's
initial threshold (0.5: about a quarter of the agents overridden, the backup runs often) and at
a low one (0.1: few overridden), and in intervene mode with Eq. (1) adapting the thresholds
(which adds the outcome function to every step).  Short blocks of episodes alternate between
raw and shielded so other load on the machine hits both alike; the minimum over blocks is the
least-disturbed estimate (the verdict uses it), the median is printed beside it. Beside them,
the wrapper's own time: within the shielded blocks, the time outside the wrapped environment's
step and reset, over the time inside them (one process, the same steps: other load on the
machine hardly moves it).

Run: python benchmarks/pettingzoo_shield_overhead.py [--episodes 4] [--repeats 15]
         [--clock cpu|wall]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from dsmarl.shield import ShieldedParallelEnv
from dsmarl.spec import load_spec

SPEC = Path(__file__).resolve().parents[1] / "specs" / "mpe-spread" / "ds-maddpg.yaml"
STEPS = 25

_clock = time.thread_time


def _make_raw():
    from mpe2 import simple_spread_v4

    return simple_spread_v4.parallel_env(N=3, max_cycles=STEPS, continuous_actions=True)


def _actions(env, episodes: int) -> list[list[dict[str, np.ndarray]]]:
    """Random actions for every step of `episodes` episodes, drawn once for both runs."""
    rng = np.random.default_rng(0)
    shape = env.action_space(env.possible_agents[0]).shape
    return [
        [
            {a: rng.uniform(0, 1, shape).astype(np.float32) for a in env.possible_agents}
            for _ in range(STEPS)
        ]
        for _ in range(episodes)
    ]


class _InnerClock:
    """Accumulates the time spent inside the wrapped environment's step and reset."""

    def __init__(self, shielded) -> None:
        self.seconds = 0.0
        inner = shielded.env
        for name in ("step", "reset"):
            setattr(inner, name, self._timed(getattr(inner, name)))

    def _timed(self, method):
        def timed(*args, **kwargs):
            start = _clock()
            try:
                return method(*args, **kwargs)
            finally:
                self.seconds += _clock() - start

        return timed


def _time_episodes(env, plan: list[list[dict[str, np.ndarray]]]) -> float:
    """Seconds per step over the planned episodes (resets included)."""
    steps = 0
    start = _clock()
    for episode, actions in enumerate(plan):
        env.reset(seed=episode)
        for step_actions in actions:
            if not env.agents:
                break
            env.step(step_actions)
            steps += 1
    return (_clock() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=4, help="episodes per block")
    parser.add_argument("--repeats", type=int, default=15, help="blocks of each kind")
    parser.add_argument(
        "--clock",
        choices=("cpu", "wall"),
        default="cpu",
        help="cpu: this thread's CPU time (default: robust on a shared machine); wall: elapsed",
    )
    args = parser.parse_args()
    global _clock
    _clock = time.thread_time if args.clock == "cpu" else time.perf_counter

    spec = load_spec(SPEC)
    raw = _make_raw()
    plan = _actions(raw, args.episodes)
    cases = {
        "intervene, th 0.5 (the spec's initial)": {"thresholds": {"cross": 0.5}},
        "intervene, th 0.1": {"thresholds": {"cross": 0.1}},
        "intervene, th 0.1, Eq. (1) adapting": {"thresholds": {"cross": 0.1}, "adapt": True},
    }
    shielded = {label: ShieldedParallelEnv(_make_raw(), spec, **kw) for label, kw in cases.items()}
    for env in (raw, *shielded.values()):  # warm-up: imports, caches, first allocations
        _time_episodes(env, plan[:1])

    print(
        f"MPE simple_spread N=3, {args.repeats} x {args.episodes}-episode blocks of {STEPS} "
        f"steps, alternating, {args.clock} time (min / median per step)"
    )
    worst = 0.0
    for label, env in shielded.items():
        times_raw, times_shielded, overridden = [], [], []
        inner = _InnerClock(env)
        for _ in range(args.repeats):
            times_raw.append(_time_episodes(raw, plan))
            times_shielded.append(_time_episodes(env, plan))
        block_steps = sum(len(actions) for actions in plan)  # every episode runs to its end
        steps = args.repeats * block_steps
        own = (sum(times_shielded) * block_steps - inner.seconds) / steps  # per step
        overridden = _override_rate(env, plan)
        print(
            f"{label}: {overridden:.1%} of agent-steps overridden; the wrapper's own time "
            f"{own * 1e6:.1f} us per step = {own / (inner.seconds / steps):.3f} of the wrapped "
            "environment's"
        )
        for name, pick in (("min", min), ("median", statistics.median)):
            t_raw, t_shielded = pick(times_raw), pick(times_shielded)
            ratio = (t_shielded - t_raw) / t_raw
            if name == "min":
                worst = max(worst, ratio)
            print(
                f"  {name:6s} raw {t_raw * 1e6:7.1f} us  shielded {t_shielded * 1e6:7.1f} us  "
                f"(shielded - raw) / raw = {ratio:.3f}"
            )
    verdict = "OK" if worst <= 0.10 else "ABOVE TARGET"
    print(f"overhead ratio (min estimates, worst case) {worst:.3f}, target <= 0.10: {verdict}")


def _override_rate(env, plan) -> float:
    overridden = total = 0
    for episode, actions in enumerate(plan):
        env.reset(seed=episode)
        for step_actions in actions:
            if not env.agents:
                break
            infos = env.step(step_actions)[4]
            overridden += sum(info["shield"]["overridden"] for info in infos.values())
            total += len(infos)
    return overridden / total


if __name__ == "__main__":
    main()
