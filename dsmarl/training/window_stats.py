"""Per-window statistics: one row of metrics.csv per N finished training episodes.

Finished episodes arrive in the order they finished, already cut at window ends by the trainer's
window clock (dsmarl.core.window_clock), the same cuts the threshold controller gets, so a row's
rates are over exactly the N episodes of its window.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dsmarl.training.rates import episode_fields, episode_rates, unsafe_any


@dataclass
class WindowStats:
    """A window's episodes and steps; `events` and `outcomes` are the task's (the metrics of
    design §10)."""

    events: tuple[str, ...] = ()
    outcomes: tuple[str, ...] = ()
    episodes: dict[str, list[np.ndarray]] = field(default_factory=dict)
    agent_steps: int = 0
    overridden_agent_steps: int = 0
    losses: dict[str, list[float]] = field(default_factory=dict)

    def add_steps(self, agent_steps: int, overridden: int) -> None:
        self.agent_steps += int(agent_steps)
        self.overridden_agent_steps += int(overridden)

    def add_losses(self, losses: dict[str, float]) -> None:
        for name, value in losses.items():
            self.losses.setdefault(name, []).append(float(value))

    def add_episodes(self, finished: dict[str, np.ndarray]) -> None:
        """Add finished episodes of the open window (one piece of the window clock's cut)."""
        # each episode's record (rates.episode_record) and its return, which the trainer sums
        for name in (*episode_fields(self.events, self.outcomes), "episode_return"):
            self.episodes.setdefault(name, []).append(finished[name])

    def open_episodes(self) -> dict[str, np.ndarray]:
        """The open window's episodes so far, each field concatenated."""
        return {name: np.concatenate(parts) for name, parts in self.episodes.items()}

    def close(self) -> dict[str, Any]:
        """The open window's summary (its rates, counts and mean losses); opens the next."""
        e = {name: np.concatenate(parts) for name, parts in self.episodes.items()}
        summary: dict[str, Any] = episode_rates(
            e, self.agent_steps, self.overridden_agent_steps, self.events, self.outcomes
        )
        summary["shield_termination_rate"] = float(e["shield_terminated"].mean())
        summary["unsafe_episodes"] = int(unsafe_any(e, self.events).sum())
        for name, values in self.losses.items():
            summary[name] = float(np.mean(values))
        self.episodes, self.losses = {}, {}
        self.agent_steps = self.overridden_agent_steps = 0
        return summary

    def state_dict(self) -> dict[str, Any]:
        return {
            "episodes": {k: [a.copy() for a in v] for k, v in self.episodes.items()},
            "agent_steps": self.agent_steps,
            "overridden_agent_steps": self.overridden_agent_steps,
            "losses": {k: list(v) for k, v in self.losses.items()},
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.episodes = {k: [np.asarray(a) for a in v] for k, v in state["episodes"].items()}
        self.agent_steps = int(state["agent_steps"])
        self.overridden_agent_steps = int(state["overridden_agent_steps"])
        self.losses = {k: list(v) for k, v in state["losses"].items()}
