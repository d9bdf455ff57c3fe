"""How close policies get to simple_spread's landmarks: a measure finer than success.

Success on simple_spread (design §15) asks every landmark to have its own agent within 0.1 at
the last step. This prints, over greedy episodes, the mean distance from each landmark to its
nearest agent at the last step, beside the success rate, for the scripted greedy assignment,
random forces and the policies of trained runs (each under no shield):

    python examples/mpe_landmark_distance.py docs/results/learning/mpe-spread-maddpg-s0
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dsmarl.envs.mpe import greedy_forces
from dsmarl.envs.parallel_vec_env import VecParallelEnv
from dsmarl.spec import load_spec

SPEC = Path(__file__).resolve().parents[1] / "specs" / "mpe-spread" / "maddpg.yaml"


def landmark_distance(
    task, act: Callable[[np.ndarray], np.ndarray], episodes: int = 200, seed: int = 123
) -> tuple[float, float]:
    """(mean distance from each landmark to its nearest agent at the last step, success rate)."""
    env = VecParallelEnv(task, num_envs=min(episodes, 50), seed=seed)
    landmarks = task.layout()["landmarks"]
    observations = env.observe()
    distances: list[float] = []
    successes: list[bool] = []
    while len(distances) < episodes:
        result = env.step(act(observations))
        for k in np.flatnonzero(result.done):
            # agent i observes l_k - p_i: the norms are the agent-landmark distances
            relative = result.final_observations[k][:, landmarks].reshape(env.n_agents, -1, 2)
            distances.append(float(np.linalg.norm(relative, axis=-1).min(axis=0).mean()))
            successes.append(bool(result.success[k]))
        observations = result.observations
    return float(np.mean(distances[:episodes])), float(np.mean(successes[:episodes]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", type=Path, help="run directories on simple_spread")
    parser.add_argument("--episodes", type=int, default=200)
    args = parser.parse_args()
    task = load_spec(SPEC).env
    layout = task.layout()
    rng = np.random.default_rng(0)
    policies = {
        "scripted greedy assignment": lambda o: greedy_forces(o, layout),
        "random forces": lambda o: rng.uniform(-1, 1, (*o.shape[:2], 2)),
    }
    if args.runs:
        from dsmarl.training.run_eval import load_policy

        for run in args.runs:
            learner = load_policy(run)[1]
            policies[str(run)] = lambda o, learner=learner: learner.act(o, 0.0)
    print(f"{'policy':52s} {'landmark distance':>17s} {'success':>8s}  ({args.episodes} episodes)")
    for name, act in policies.items():
        distance, success = landmark_distance(task, act, args.episodes)
        print(f"{name:52s} {distance:17.3f} {success:8.3f}")


if __name__ == "__main__":
    main()
