"""The keep-out task shielded in Python, no YAML: the same episodes with the same actions on the
raw environment and on the shielded one.

    python examples/keepout/shield_keepout.py [--episodes 200]

The actions steer every agent straight at its target, with noise, so that about half the
agents' paths cross the keep-out zone. Prints the share of episodes in which some agent entered
the zone (the task's event `zone`) and how often the shield overrode an agent's action; the
threshold adapts by Eq. (1) over windows of 50 episodes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from keepout import KeepOutEnv, keepout_outcomes, zone_clearance, zone_escape

from dsmarl.core.layout import SliceLayout
from dsmarl.shield import Category, ShieldedParallelEnv

# --8<-- [start:shield]
OBSERVATION = {"velocity": (0, 3), "position": (3, 6), "zone": (6, 9), "target": (9, 12)}
CONSTANTS = {"zone_radius": 0.5, "target_radius": 0.4}


def shielded_env() -> ShieldedParallelEnv:
    return ShieldedParallelEnv(
        KeepOutEnv(n_agents=4, dims=3),
        categories=[Category("zone", zone_clearance, threshold=0.1, delta=0.02)],
        backup=zone_escape,
        observation=OBSERVATION,
        constants=CONSTANTS,
        motion={"dt": 0.1, "damping": 0.25, "sensitivity": 3.0, "mass": 1.0, "max_speed": 1.0},
        outcomes=keepout_outcomes,
        mode="intervene",
        adapt=True,
        band=(0.03, 0.06),
        window=50,
    )


# --8<-- [end:shield]


# --8<-- [start:play]
def play(env, episodes: int) -> dict[str, float]:
    """Noisy steering to the targets: episodes with a zone entry, overrides per agent-step."""
    layout = SliceLayout.of(4, 12, OBSERVATION, CONSTANTS)
    rng = np.random.default_rng(0)
    agent_steps = overridden = entered = 0
    for episode in range(episodes):
        observations, infos = env.reset(seed=episode)
        inside = False
        while env.agents:
            agents = list(env.agents)
            before = np.stack([observations[a] for a in agents])[None]
            to_target = before[0, :, 9:12]
            steer = to_target / np.linalg.norm(to_target, axis=1, keepdims=True)
            noisy = np.clip(steer + rng.normal(0, 0.3, steer.shape), -1, 1)
            observations, _, _, _, infos = env.step(dict(zip(agents, noisy, strict=True)))
            after = np.stack([observations[a] for a in agents])[None]
            inside |= bool(keepout_outcomes(before, after, [infos], layout).events["zone"].any())
            agent_steps += len(agents)
            overridden += sum(infos[a].get("shield_overridden", False) for a in agents)
        entered += inside
    return {
        "episodes with a zone entry": entered / episodes,
        "overridden per agent-step": round(overridden / agent_steps, 4),
    }


# --8<-- [end:play]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=200)
    episodes = parser.parse_args().episodes
    raw = play(KeepOutEnv(n_agents=4, dims=3), episodes)
    env = shielded_env()
    shielded = play(env, episodes)
    print(f"raw      {raw}")
    print(f"shielded {shielded}; thresholds after {episodes} episodes: {env.thresholds}")


if __name__ == "__main__":
    main()
