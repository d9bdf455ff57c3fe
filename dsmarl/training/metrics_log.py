"""metrics.csv: one row per window, appended as windows close, truncated back on resume."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from dsmarl.common.files import atomic_write_text
from dsmarl.training.rates import rate_keys

WALL_TIME = "wall_time_s"  # the only column that differs between identical runs


def columns_for(
    events: tuple[str, ...],
    outcomes: tuple[str, ...],
    category_names: list[str],
    measure_names: tuple[str, ...] = (),
) -> list[str]:
    """The columns of a run's metrics.csv: the window, the task's rates (its events and own
    ends, rates.rate_keys), the shield's and the learner's, the periodic evaluation's (with the
    task's measures), each category's threshold, the wall time."""
    rates = rate_keys(events, outcomes)
    return [
        "window", "episodes", "phase", "mode",
        *rates[: rates.index("timeout_rate") + 1],
        "shield_termination_rate", "intervention_rate",
        "mean_return", "mean_length", "unsafe_episodes",
        "critic_loss", "actor_loss", "cost_loss",
        "eval_success_rate", "eval_unsafety_rate",
        "eval_unshielded_success_rate", "eval_unshielded_unsafety_rate",
        *(f"eval_{name}" for name in measure_names),
        "env_steps", "update_rounds",
        *(f"threshold_{name}" for name in category_names),
        WALL_TIME,
    ]  # fmt: skip


def _format(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


class MetricsLog:
    def __init__(self, path: Path, columns: list[str]) -> None:
        self.path = Path(path)
        self.columns = columns

    def start(self, keep_rows: int) -> None:
        """Keep the header and the first `keep_rows` rows (those a checkpoint covers)."""
        rows = self.read()[:keep_rows] if self.path.exists() else []
        buffer = io.StringIO()
        # A row of a run made by an older release may hold a column this one does not write.
        writer = csv.DictWriter(
            buffer, fieldnames=self.columns, lineterminator="\n", extrasaction="ignore"
        )
        writer.writeheader()
        for row in rows:
            writer.writerow(row)
        atomic_write_text(self.path, buffer.getvalue())

    def append(self, rows: list[dict[str, Any]]) -> None:
        with open(self.path, "a", newline="") as file:
            writer = csv.writer(file, lineterminator="\n")
            for row in rows:
                writer.writerow([_format(row.get(column)) for column in self.columns])

    def read(self) -> list[dict[str, str]]:
        with open(self.path, newline="") as file:
            return list(csv.DictReader(file))
