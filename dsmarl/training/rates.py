"""The rates of a set of finished episodes: one definition for metrics.csv, eval.json and the CLI.

Definitions (design §10): a rate is the fraction of episodes that ended so (success, one of the
task's own ends such as the flocking task's out_of_arena, the time limit), or in which a real
unsafety of an event happened (`unsafety_rate_<event>` per event the task reports,
`unsafety_rate` for any of them); the intervention rate is the fraction of agent-steps whose
action the shield replaced. The events and ends are the task's (`env.events`,
`env.outcome_names`): nothing here names one.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np


def rate_keys(events: Sequence[str], outcomes: Sequence[str]) -> tuple[str, ...]:
    """The rates of a task, in the order of metrics.csv and eval.json."""
    return (
        "success_rate",
        "unsafety_rate",
        *(f"unsafety_rate_{event}" for event in events),
        *(f"{outcome}_rate" for outcome in outcomes),
        "timeout_rate",
        "intervention_rate",
    )


def episode_fields(events: Sequence[str], outcomes: Sequence[str]) -> tuple[str, ...]:
    """What a window keeps of each finished episode (`episode_record`), its return aside."""
    return (
        "success",
        *(f"unsafe_{event}" for event in events),
        *outcomes,
        "truncated",
        "shield_terminated",
        "episode_length",
    )


def episode_record(result, rows: np.ndarray) -> dict[str, np.ndarray]:
    """The `rows` environments' entries of a StepResult, keyed by `episode_fields`."""
    record = {"success": result.success[rows]}
    record.update({f"unsafe_{event}": flags[rows] for event, flags in result.unsafe.items()})
    record.update({name: flags[rows] for name, flags in result.outcomes.items()})
    for name in ("truncated", "shield_terminated", "episode_length"):
        record[name] = getattr(result, name)[rows]
    return record


def unsafe_any(episodes: Mapping[str, np.ndarray], events: Sequence[str]) -> np.ndarray:
    """Per episode: did a real unsafety of any of the task's events happen?"""
    flags = [np.asarray(episodes[f"unsafe_{event}"], dtype=bool) for event in events]
    if not flags:
        return np.zeros(len(episodes["success"]), dtype=bool)
    return np.logical_or.reduce(flags)


def episode_rates(
    episodes: Mapping[str, np.ndarray],
    agent_steps: int,
    overridden_steps: int,
    events: Sequence[str],
    outcomes: Sequence[str],
) -> dict[str, float]:
    """Rates and means over finished episodes (`episode_record`s, concatenated)."""
    rates = {
        "success_rate": float(np.mean(episodes["success"])),
        "unsafety_rate": float(unsafe_any(episodes, events).mean()),
    }
    for event in events:
        rates[f"unsafety_rate_{event}"] = float(np.mean(episodes[f"unsafe_{event}"]))
    for outcome in outcomes:
        rates[f"{outcome}_rate"] = float(np.mean(episodes[outcome]))
    rates["timeout_rate"] = float(np.mean(episodes["truncated"]))
    rates["intervention_rate"] = overridden_steps / agent_steps if agent_steps else 0.0
    rates["mean_return"] = float(np.mean(episodes["episode_return"]))
    rates["mean_length"] = float(np.mean(episodes["episode_length"]))
    return rates
