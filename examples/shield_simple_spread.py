"""The dynamic shield around MPE's simple_spread, under any training loop (here: random actions).

    python examples/shield_simple_spread.py [--episodes 40]

Plays the same episodes (same seeds, same actions) on the raw environment and on the shielded
one, and prints the share of episodes in which two agents came into contact (the spec's `cross`
event: a contact that begins) and how often the shield overrode an agent's action. Thresholds
adapt by Eq. (1) over windows of the episodes the shielded environment sees.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from mpe2 import simple_spread_v4

from dsmarl.envs.mpe.spread import spread_outcomes
from dsmarl.shield import ShieldedParallelEnv
from dsmarl.spec import load_spec

SPEC = Path(__file__).resolve().parents[1] / "specs" / "mpe-spread" / "ds-maddpg.yaml"


def make_env():
    return simple_spread_v4.parallel_env(N=3, max_cycles=25, continuous_actions=True)


# --8<-- [start:play]
def play(env, episodes: int) -> dict[str, float]:
    """Random actions for `episodes` episodes: episodes with a contact, overrides per agent-step."""
    layout = load_spec(SPEC).env.layout()
    rng = np.random.default_rng(0)
    agent_steps = overridden = episodes_with_contact = 0
    for episode in range(episodes):
        observations, infos = env.reset(seed=episode)
        contact = False
        while env.agents:
            agents = list(env.agents)
            actions = {a: rng.uniform(0, 1, 5).astype(np.float32) for a in agents}
            before = np.stack([observations[a] for a in agents])[None]
            observations, _, _, _, infos = env.step(actions)
            after = np.stack([observations[a] for a in agents])[None]
            contact |= bool(spread_outcomes(before, after, [infos], layout).events["cross"].any())
            agent_steps += len(agents)
            overridden += sum(infos[a].get("shield_overridden", False) for a in agents)
        episodes_with_contact += contact
    return {
        "episodes with a contact": episodes_with_contact / episodes,
        "overridden per agent-step": overridden / agent_steps,
    }


# --8<-- [end:play]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=40)
    episodes = parser.parse_args().episodes
    raw = play(make_env(), episodes)
    shielded_env = ShieldedParallelEnv(make_env(), SPEC, adapt=True)
    shielded = play(shielded_env, episodes)
    print(f"raw      {raw}")
    print(f"shielded {shielded}; thresholds after {episodes} episodes: {shielded_env.thresholds}")


if __name__ == "__main__":
    main()
