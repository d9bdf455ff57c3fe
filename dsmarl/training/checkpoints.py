"""checkpoints/latest.pt and the one before it, previous.pt: a run survives a corrupt checkpoint.

Each save writes the new checkpoint in full to a temporary file, then moves latest.pt to
previous.pt and the new file to latest.pt; a kill between the two moves leaves previous.pt, which
`load_latest` falls back to.  A checkpoint that cannot be read (truncated, empty, not a
checkpoint) is reported by name, never as a traceback.
"""

from __future__ import annotations

import io
import os
import warnings
from pathlib import Path
from typing import Any

import torch

from dsmarl.common.files import atomic_write_bytes


class CheckpointError(RuntimeError):
    """No checkpoint of the run can be read."""


class Checkpoints:
    def __init__(self, directory: Path) -> None:
        self.directory = Path(directory)
        self.latest = self.directory / "latest.pt"
        self.previous = self.directory / "previous.pt"

    def save(self, state: dict[str, Any]) -> None:
        payload = io.BytesIO()
        torch.save(state, payload)
        staged = self.directory / ".next.pt"
        atomic_write_bytes(staged, payload)
        if self.latest.exists():
            os.replace(self.latest, self.previous)
        os.replace(staged, self.latest)

    def load_latest(self) -> dict[str, Any] | None:
        """The newest readable checkpoint; None when the run has none yet."""
        candidates = [p for p in (self.latest, self.previous) if p.exists()]
        if not candidates:
            return None
        failures = []
        for path in candidates:
            try:
                state = torch.load(path, weights_only=False)
                if not isinstance(state, dict) or "counters" not in state:
                    raise ValueError("not a dsmarl training checkpoint")
            except Exception as error:  # torch raises many kinds for a damaged file
                failures.append(f"{path.name}: {type(error).__name__}: {error}".splitlines()[0])
                continue
            if failures:
                warnings.warn(
                    f"{failures[0]}; resuming from {path} instead", RuntimeWarning, stacklevel=2
                )
            return state
        raise CheckpointError(
            f"no checkpoint in {self.directory} can be read ({'; '.join(failures)}); "
            "delete the run directory to start the run again"
        )

    def remove(self) -> None:
        for path in (self.latest, self.previous):
            path.unlink(missing_ok=True)
