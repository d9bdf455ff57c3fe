"""The run directory: its files, their readers and their (atomic) writers, its lock.

    RUN/spec.yaml               the resolved spec (every default filled in)
    RUN/manifest.json           status running / finished / failed, versions, seed, threads,
                                machine, timings, one entry per attempt (start or resume)
    RUN/metrics.csv             one row per window of N finished training episodes
    RUN/eval.json               the final evaluation, shielded and unshielded, training totals,
                                the final thresholds and their history
    RUN/checkpoints/latest.pt   everything needed to continue exactly (replay buffer included);
    RUN/checkpoints/previous.pt the one before it, in case latest.pt is damaged
    RUN/checkpoints/policy.pt   the trained learner, for eval, render and the report
    RUN/plugins/NAME.py         a copy of each plugin file the spec names (spec.yaml names the
                                copies, the manifest their hashes), so the directory is
                                self-contained: it works from anywhere, moved or copied
    RUN/tensorboard/            with logging.tensorboard
    RUN/.lock                   held by the one process that writes the directory

A run directory is named NAME-sSEED (`run_dir_name`), under runs/ for `dsmarl train` and under
the budget's directory for `dsmarl reproduce`.

Every file is replaced atomically, so a run killed at any instant leaves a directory that
`--resume` continues to the same numbers as an uninterrupted run (design §9).
Readers (eval, report, plot) never write here and need no lock.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

from dsmarl.common.files import (
    atomic_write_bytes,
    atomic_write_json,
    is_temporary,
    read_json,
    remove_temporaries,
)
from dsmarl.common.lock import LOCK_NAME, DirectoryLock
from dsmarl.spec import ExperimentSpec, load_spec
from dsmarl.training.checkpoints import Checkpoints
from dsmarl.training.metrics_log import MetricsLog

# What a finished run keeps (and what a repository commits): tens to hundreds of KB.
SMALL_FILES = ("spec.yaml", "manifest.json", "metrics.csv", "eval.json", "checkpoints/policy.pt")
PLUGINS = "plugins"


def run_dir_name(spec: ExperimentSpec) -> str:
    """The one naming rule of run directories: the spec's name (a file-name-safe slug) and seed."""
    return f"{spec.name}-s{spec.seed}"


class RunDir:
    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.spec_file = self.path / "spec.yaml"
        self.manifest_file = self.path / "manifest.json"
        self.metrics_file = self.path / "metrics.csv"
        self.eval_file = self.path / "eval.json"
        self.policy_file = self.path / "checkpoints" / "policy.pt"
        self.checkpoints = Checkpoints(self.path / "checkpoints")
        self.plugins_dir = self.path / PLUGINS
        self.tensorboard_dir = self.path / "tensorboard"

    def __str__(self) -> str:
        return str(self.path)

    # -- reading ----------------------------------------------------------------------------
    def is_run(self) -> bool:
        return self.spec_file.exists()

    def holds_only_leftovers(self) -> bool:
        """Nothing but what a start killed before writing spec.yaml leaves: the lock, the plugin
        copies (written just before it), the temporary file of spec.yaml's write, no checkpoint."""
        for entry in self.path.iterdir():
            empty = entry.name == "checkpoints" and entry.is_dir() and not any(entry.iterdir())
            if entry.name not in (LOCK_NAME, PLUGINS) and not empty and not is_temporary(entry):
                return False
        return True

    def spec(self) -> ExperimentSpec:
        """The run's spec; its plugins are imported only as spec/plugins.py allows a run's."""
        return load_spec(self.spec_file, trusted=False)

    def spec_or_none(self) -> ExperimentSpec | None:
        """The spec, or None where it is missing or unreadable (a plot goes on without it)."""
        try:
            return self.spec() if self.is_run() else None
        except Exception:
            return None

    def manifest(self) -> dict[str, Any] | None:
        return read_json(self.manifest_file) if self.manifest_file.exists() else None

    def status(self) -> str | None:
        """running, interrupted, finished or failed; None before the first start."""
        try:
            manifest = self.manifest()
        except (OSError, ValueError):
            return None
        return None if manifest is None else manifest.get("status")

    def seed(self) -> int | None:
        try:
            manifest = self.manifest()
        except (OSError, ValueError):
            manifest = None
        if manifest is not None and "seed" in manifest:
            return int(manifest["seed"])
        stem = self.path.name.rsplit("-s", 1)
        return int(stem[1]) if len(stem) == 2 and stem[1].isdigit() else None

    def evaluation(self) -> dict[str, Any]:
        return read_json(self.eval_file)

    def windows_written(self) -> int:
        try:
            with open(self.metrics_file) as file:
                return max(sum(1 for _ in file) - 1, 0)
        except OSError:
            return 0

    def metric_rows(self) -> list[dict[str, str]]:
        if not self.metrics_file.exists():
            return []
        with open(self.metrics_file, newline="") as file:
            return list(csv.DictReader(file))

    # -- writing (by the process holding the lock) ------------------------------------------
    def lock(self) -> DirectoryLock:
        return DirectoryLock(self.path, "run directory")

    def remove_temporaries(self) -> list[Path]:
        """Remove the temporary files of writes a killed process left (a checkpoint's can be
        half a gigabyte); only the holder of the lock calls this."""
        folders = (self.path, self.checkpoints.directory, self.plugins_dir)
        return [path for folder in folders for path in remove_temporaries(folder)]

    def metrics_log(self, columns: list[str]) -> MetricsLog:
        """metrics.csv's writer (appends rows as windows close, truncates back on resume) for
        `metrics_log.columns_for`'s columns."""
        return MetricsLog(self.metrics_file, columns)

    def write_spec(self, text: str) -> None:
        atomic_write_bytes(self.spec_file, text.encode())

    def write_manifest(self, manifest: dict[str, Any]) -> None:
        atomic_write_json(self.manifest_file, manifest)

    def write_evaluation(self, result: dict[str, Any]) -> None:
        atomic_write_json(self.eval_file, result)

    def write_policy(self, payload: bytes) -> None:
        atomic_write_bytes(self.policy_file, payload)

    def write_plugin(self, name: str, payload: bytes) -> None:
        atomic_write_bytes(self.plugins_dir / name, payload)

    def small_files(self) -> dict[str, bytes]:
        """SMALL_FILES and the plugin copies, by their path in the directory: what a run that
        trained on another machine (Ray) sends back to the driver's copy of the directory."""
        names = [name for name in SMALL_FILES if (self.path / name).exists()]
        if self.plugins_dir.is_dir():
            names += [f"{PLUGINS}/{p.name}" for p in sorted(self.plugins_dir.glob("*.py"))]
        return {name: (self.path / name).read_bytes() for name in names}

    def write_small_files(self, files: dict[str, bytes]) -> None:
        """Write what `small_files` returned (its names only: nothing outside the directory)."""
        for name, payload in files.items():
            plugin = name.startswith(f"{PLUGINS}/") and Path(name).parent == Path(PLUGINS)
            if name not in SMALL_FILES and not (plugin and name.endswith(".py")):
                raise ValueError(f"{name!r} is not one of a run directory's small files")
            atomic_write_bytes(self.path / name, payload)
