"""Progress of a training run: a rich live bar, one log line per window, or nothing."""

from __future__ import annotations

import sys
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn


class Reporter:
    """Silent; the base of the others."""

    def start(self, name: str, total: int, done: int) -> None: ...

    def advance(self, episodes: int) -> None: ...

    def window(self, row: dict[str, Any]) -> None: ...

    def stop(self) -> None: ...


def _summary(row: dict[str, Any]) -> str:
    thresholds = " ".join(
        f"th_{k.removeprefix('threshold_')}={v:.2f}"
        for k, v in row.items()
        if k.startswith("threshold_")
    )
    return (
        f"{row['mode']:<9} success {row['success_rate']:.2f} unsafe {row['unsafety_rate']:.2f} "
        f"term {row['shield_termination_rate']:.2f} interv {row['intervention_rate']:.3f} {thresholds}"
    )


class LogReporter(Reporter):
    """--quiet: a plain line per window, for log files."""

    def __init__(self, stream=None) -> None:
        self.stream = stream or sys.stderr
        self.name = ""

    def start(self, name: str, total: int, done: int) -> None:
        self.name, self.total = name, total

    def window(self, row: dict[str, Any]) -> None:
        print(
            f"[{self.name}] episodes {row['episodes']}/{self.total} {_summary(row)}",
            file=self.stream,
            flush=True,
        )


class RichReporter(Reporter):
    def __init__(self, console: Console | None = None) -> None:
        self.progress = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[status]}"),
            TimeRemainingColumn(),
            console=console or Console(stderr=True),
            transient=False,
        )
        self.task = None

    def start(self, name: str, total: int, done: int) -> None:
        self.progress.start()
        self.task = self.progress.add_task(name, total=total, completed=done, status="")

    def advance(self, episodes: int) -> None:
        self.progress.update(self.task, completed=episodes)

    def window(self, row: dict[str, Any]) -> None:
        self.progress.update(self.task, completed=row["episodes"], status=_summary(row))

    def stop(self) -> None:
        self.progress.stop()
