"""A run directory (DESIGN §8) and the functions behind `dsmarl train` and `dsmarl eval`.

    RUN/spec.yaml        the resolved spec (every default filled in)
    RUN/manifest.json    status running / finished / failed, versions, seed, threads, timings
    RUN/metrics.csv      one row per window of N finished training episodes
    RUN/eval.json        the final evaluation, shielded and unshielded, and training totals
    RUN/checkpoints/     latest.pt (everything to continue exactly; a finished run deletes it
                         when logging.keep_final_checkpoint is false), policy.pt (for eval)

Every file is replaced atomically, so a run killed at any instant leaves a directory that
`--resume` continues from its last checkpoint to the same numbers as an uninterrupted run.
"""

from __future__ import annotations

import io
import time
import warnings
from pathlib import Path
from typing import Any

import numba
import torch

from dsmarl import __version__
from dsmarl.common.cores import free_cores
from dsmarl.common.files import atomic_write_bytes, atomic_write_json, read_json
from dsmarl.common.lock import LOCK_NAME, DirectoryLock, DirectoryLocked
from dsmarl.learners import NonFiniteError
from dsmarl.spec import ExperimentSpec, SpecError, dump_spec, load_spec, load_spec_text
from dsmarl.training.checkpoints import CheckpointError, Checkpoints
from dsmarl.training.manifest import git_commit, machine, new_manifest, now
from dsmarl.training.methods import build_method, method_class
from dsmarl.training.metrics_log import MetricsLog, columns_for
from dsmarl.training.progress import Reporter
from dsmarl.training.scaling import scale_episodes
from dsmarl.training.trainer import Trainer


class RunInputError(ValueError):
    """The run cannot start as asked (exit code 2): nothing in the run directory is touched."""


class UnresolvableBandWarning(UserWarning):
    """The window N is too small to see an unsafety rate at a band's lower edge."""


class RunFailed(RuntimeError):
    """The run started and failed (exit code 1); the manifest says why."""


def prepare_spec(
    path: str | Path, seed: int | None = None, episodes_scale: float = 1.0
) -> ExperimentSpec:
    """Load a spec file, override its seed, scale its episodes; raise SpecError on bad input."""
    spec = load_spec(path)
    if seed is not None:
        spec = spec.model_copy(update={"seed": seed})
    return scale_episodes(spec, episodes_scale)


def set_threads(threads: int | None, spec: ExperimentSpec) -> int:
    """Set torch's and numba's thread counts; return the count used."""
    count = threads or spec.threads or free_cores()
    if count < 1:
        raise RunInputError(f"--threads must be >= 1, got {count}")
    if count > free_cores():
        warnings.warn(
            f"{count} threads on {free_cores()} free cores: oversubscribed threads slow training",
            stacklevel=2,
        )
    torch.set_num_threads(count)
    numba.set_num_threads(min(count, numba.config.NUMBA_NUM_THREADS))
    return count


def _resume_threads(threads: int | None, manifest: dict[str, Any]) -> int | None:
    """The thread count of a resumed run: the one it used; another count is refused."""
    used = manifest.get("threads", {}).get("torch")
    if used is None:
        return threads
    if threads is not None and threads != used:
        raise RunInputError(
            f"this run used {used} thread(s), and another thread count changes the numbers; "
            f"resume it with --threads {used} (or leave --threads out)"
        )
    return int(used)


def check_spec(path: str | Path) -> ExperimentSpec:
    """`dsmarl spec validate`: load a spec and build its shield, as `train` would."""
    spec = load_spec(path)
    build_method(spec)
    return spec


def read_run_spec(run_dir: Path) -> ExperimentSpec:
    path = Path(run_dir) / "spec.yaml"
    if not path.exists():
        raise RunInputError(f"{run_dir} is not a run directory (no spec.yaml)")
    return load_spec(path)


def run_status(run_dir: Path) -> str | None:
    manifest = Path(run_dir) / "manifest.json"
    return read_json(manifest)["status"] if manifest.exists() else None


def _only_leftovers(run_dir: Path) -> bool:
    """Nothing but what a start killed before writing spec.yaml leaves: the lock, no checkpoint."""
    for path in run_dir.iterdir():
        empty_checkpoints = path.name == "checkpoints" and path.is_dir() and not any(path.iterdir())
        if path.name != LOCK_NAME and not empty_checkpoints:
            return False
    return True


def _check_run_directory(run_dir: Path, spec_text: str, resume: bool) -> bool:
    """Return True when an existing run is to be resumed; raise RunInputError if it cannot be."""
    if run_dir.exists() and not run_dir.is_dir():
        raise RunInputError(f"--out {run_dir} is a file, not a directory; choose another --out")
    existing = run_dir / "spec.yaml"
    if not run_dir.exists() or _only_leftovers(run_dir):
        return False
    if not existing.exists():
        raise RunInputError(
            f"{run_dir} exists and is not a dsmarl run directory; choose another --out"
        )
    if not resume:
        raise RunInputError(
            f"{run_dir} already holds a run; pass --resume to continue it, or choose another --out"
        )
    if load_spec(existing) != load_spec_text(spec_text):
        raise RunInputError(
            f"{run_dir} was started with a different spec (or seed or scale); it cannot be resumed with this one"
        )
    return True


def train(
    spec: ExperimentSpec,
    run_dir: str | Path,
    *,
    resume: bool = False,
    threads: int | None = None,
    reporter: Reporter | None = None,
) -> dict[str, Any]:
    """Train `spec` into `run_dir`; return eval.json's content. Raises RunInputError, RunFailed.

    Everything that can be checked is checked before the run directory is created, so a start
    that fails on bad input leaves nothing behind that would block a corrected retry.
    """
    run_dir = Path(run_dir)
    reporter = reporter or Reporter()
    spec_text = dump_spec(spec)
    if threads is not None and threads < 1:
        raise RunInputError(f"--threads must be >= 1, got {threads}")
    resuming = _check_run_directory(run_dir, spec_text, resume)
    manifest_path = run_dir / "manifest.json"
    if resuming and manifest_path.exists():
        threads = _resume_threads(threads, read_json(manifest_path))
    _warn_unresolvable_band(spec)
    try:
        lock = DirectoryLock(run_dir, "run directory").acquire()
    except DirectoryLocked as error:
        raise RunInputError(str(error)) from None
    except OSError as error:
        raise RunInputError(
            f"cannot create the run directory {run_dir}: {error.strerror}"
        ) from None
    try:
        # Again under the lock: the first check may have raced with another writer.
        resuming = _check_run_directory(run_dir, spec_text, resume)
        if resuming and run_status(run_dir) == "finished":
            return read_json(run_dir / "eval.json")
        return _train_locked(spec, spec_text, run_dir, resuming, threads, reporter)
    finally:
        lock.release()


def _train_locked(spec, spec_text, run_dir, resuming, threads, reporter) -> dict[str, Any]:
    thread_count = set_threads(threads, spec)
    trainer = Trainer(spec)
    checkpoints = Checkpoints(run_dir / "checkpoints")
    if resuming:
        _warn_other_machine(read_json(run_dir / "manifest.json"))
        try:
            state = checkpoints.load_latest()
        except CheckpointError as error:
            manifest = read_json(run_dir / "manifest.json")
            _fail(
                manifest,
                run_dir / "manifest.json",
                float(manifest.get("wall_time_s", 0.0)),
                time.perf_counter(),
                str(error),
            )
            raise RunFailed(str(error)) from None
        if state is not None:
            trainer.load_state_dict(state)
    if not resuming:
        # spec.yaml first: with it, the directory is a run that --resume continues.
        atomic_write_bytes(run_dir / "spec.yaml", spec_text.encode())
    (run_dir / "checkpoints").mkdir(exist_ok=True)
    manifest_path = run_dir / "manifest.json"
    manifest = (
        read_json(manifest_path)
        if resuming and manifest_path.exists()
        else new_manifest(spec_text, spec.seed, thread_count, spec.learner.device)
    )
    metrics = MetricsLog(
        run_dir / "metrics.csv", columns_for([c.name for c in spec.shield.categories])
    )
    metrics.start(keep_rows=trainer.counters.windows)
    threads_used = {"torch": thread_count, "numba": numba.get_num_threads()}
    manifest.update(status="running", error=None, threads=threads_used)
    manifest["attempts"].append(
        {
            "started": now(),
            "from_episode": trainer.counters.episodes,
            "threads": threads_used,
            "git_commit": git_commit(),
            "dsmarl": __version__,
            "machine": machine(),
        }
    )
    atomic_write_json(manifest_path, manifest)

    started = time.perf_counter()
    wall_before = float(manifest.get("wall_time_s", 0.0))
    writer = _tensorboard(spec, run_dir)
    reporter.start(spec.name, trainer.total_episodes, trainer.counters.episodes)
    try:
        _loop(trainer, metrics, checkpoints, reporter, writer, wall_before, started)
        checkpoints.save(trainer.state_dict())
        result = _finish(trainer, run_dir)
    except NonFiniteError as error:
        _fail(manifest, manifest_path, wall_before, started, f"non-finite values: {error}")
        raise RunFailed(
            f"{spec.name}: {error}; the last good checkpoint is kept in {checkpoints.latest}"
        ) from None
    except BaseException as error:
        _fail(manifest, manifest_path, wall_before, started, f"{type(error).__name__}: {error}")
        raise
    finally:
        reporter.stop()
        if writer is not None:
            writer.close()
    manifest.update(
        status="finished", finished=now(), wall_time_s=wall_before + time.perf_counter() - started
    )
    atomic_write_json(manifest_path, manifest)
    if not spec.logging.keep_final_checkpoint:
        # Only after the manifest says finished: until then a killed run resumes from it.
        checkpoints.remove()
    return result


def _warn_other_machine(manifest: dict[str, Any]) -> None:
    started_on = manifest.get("machine")
    here = machine()
    keys = ("llvm_host_cpu", "torch_cpu_capability")
    if started_on and any(started_on.get(k) != here[k] for k in keys):
        warnings.warn(
            f"this run started on another kind of CPU ({started_on.get('llvm_host_cpu')}, "
            f"{started_on.get('torch_cpu_capability')}; here {here['llvm_host_cpu']}, "
            f"{here['torch_cpu_capability']}): it continues, but not bit for bit as it would have there",
            stacklevel=3,
        )


def _warn_unresolvable_band(spec: ExperimentSpec) -> None:
    """Warn when N episodes cannot show a rate at or below a band's lower edge but 0."""
    window = spec.shield.window
    for index, phase in enumerate(spec.schedule):
        if method_class(spec).dynamic and phase.band and 0 < window * phase.band.lower < 1:
            warnings.warn(
                f"window N = {window} cannot resolve phase {index + 1}'s band lower edge "
                f"{phase.band.lower} (N x lower < 1): only a window without unsafety loosens "
                "the thresholds, and they mostly tighten",
                UnresolvableBandWarning,
                stacklevel=3,
            )


def _loop(trainer, metrics, checkpoints, reporter, writer, wall_before, started) -> None:
    spec = trainer.spec
    every_eval = spec.evaluation.every_windows
    every_checkpoint = spec.logging.checkpoint_every_windows
    steps = 0
    while not trainer.finished:
        rows = trainer.step()
        steps += 1
        if not rows:
            if steps % 64 == 0:
                reporter.advance(trainer.counters.episodes)
            continue
        checkpoint = False
        for row in rows:
            if every_eval and row["window"] % every_eval == 0:
                row.update(trainer.periodic_evaluation(spec.evaluation.periodic_episodes))
            row["wall_time_s"] = wall_before + time.perf_counter() - started
            checkpoint |= row["window"] % every_checkpoint == 0
            reporter.window(row)
            if writer is not None:
                for key, value in row.items():
                    if isinstance(value, float | int) and key not in ("window", "episodes"):
                        writer.add_scalar(key, value, row["episodes"])
        metrics.append(rows)
        if checkpoint:
            checkpoints.save(trainer.state_dict())


def _finish(trainer: Trainer, run_dir: Path) -> dict[str, Any]:
    result = trainer.final_evaluation()
    counters = trainer.counters
    result["training"] = {
        "episodes": counters.episodes,
        "total_unsafety_rate": counters.unsafe_episodes / max(counters.episodes, 1),
        "total_success_rate": counters.success_episodes / max(counters.episodes, 1),
        "shield_termination_rate": counters.shield_terminations / max(counters.episodes, 1),
        "env_steps": counters.transitions,
        "update_rounds": counters.update_rounds,
    }
    if trainer.controller is not None:
        result["threshold_history"] = [
            {
                "episodes": episode,
                **dict(zip(trainer.controller.names, map(float, values), strict=True)),
            }
            for episode, values in trainer.controller.history
        ]
    policy = io.BytesIO()
    torch.save(
        {"learner": trainer.learner.state_dict(), "thresholds": result["thresholds"]}, policy
    )
    atomic_write_bytes(run_dir / "checkpoints" / "policy.pt", policy)
    atomic_write_json(run_dir / "eval.json", result)
    return result


def _fail(manifest, path, wall_before, started, message: str) -> None:
    manifest.update(
        status="failed", error=message, wall_time_s=wall_before + time.perf_counter() - started
    )
    atomic_write_json(path, manifest)


def _tensorboard(spec: ExperimentSpec, run_dir: Path):
    if not spec.logging.tensorboard:
        return None
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        import warnings

        warnings.warn(
            "logging.tensorboard is set but tensorboard is not installed; skipping", stacklevel=2
        )
        return None
    return SummaryWriter(log_dir=str(run_dir / "tensorboard"))


__all__ = [
    "RunFailed",
    "RunInputError",
    "SpecError",
    "check_spec",
    "prepare_spec",
    "read_run_spec",
    "run_status",
    "train",
]
