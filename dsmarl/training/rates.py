"""The rates of a set of finished episodes: one definition for metrics.csv, eval.json and the CLI.

Definitions (design §10): a rate is the fraction of episodes that ended so
(success, out of the arena, time limit), or in which a real unsafety of an event happened
(`unsafety_rate_<event>` per event the environment reports, `unsafety_rate` for any event); the
intervention rate is the fraction of agent-steps whose action the shield replaced.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from dsmarl.spec.shield import KNOWN_EVENTS

RATE_KEYS = (
    "success_rate",
    "unsafety_rate",
    *(f"unsafety_rate_{event}" for event in KNOWN_EVENTS),
    "out_of_arena_rate",
    "timeout_rate",
    "intervention_rate",
)


def unsafe_any(episodes: Mapping[str, np.ndarray]) -> np.ndarray:
    """Per episode: did a real unsafety of any event happen?"""
    flags = [np.asarray(episodes[f"unsafe_{event}"], dtype=bool) for event in KNOWN_EVENTS]
    return np.logical_or.reduce(flags)


def episode_rates(
    episodes: Mapping[str, np.ndarray], agent_steps: int, overridden_steps: int
) -> dict[str, float]:
    """Rates and means over finished episodes (arrays keyed as VecFlockingEnv's results)."""
    rates = {
        "success_rate": float(np.mean(episodes["success"])),
        "unsafety_rate": float(unsafe_any(episodes).mean()),
    }
    for event in KNOWN_EVENTS:
        rates[f"unsafety_rate_{event}"] = float(np.mean(episodes[f"unsafe_{event}"]))
    rates["out_of_arena_rate"] = float(np.mean(episodes["out_of_arena"]))
    rates["timeout_rate"] = float(np.mean(episodes["truncated"]))
    rates["intervention_rate"] = overridden_steps / agent_steps if agent_steps else 0.0
    rates["mean_return"] = float(np.mean(episodes["episode_return"]))
    rates["mean_length"] = float(np.mean(episodes["episode_length"]))
    return rates
