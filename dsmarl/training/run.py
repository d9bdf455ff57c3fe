"""`dsmarl train`: check everything, take the run directory's lock, then start or resume a run.

    spec = prepare_spec("specs/flocking/ds-maddpg.yaml", seed=1, episodes_scale=0.01)
    train(spec, "runs/ds-maddpg-s1", threads=1)      # eval.json's content

A resume continues the same experiment or is refused: another spec, seed, scale or thread count
would change the numbers. The files themselves are described in training/run_dir.py.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numba
import torch

from dsmarl.common.cores import free_cores
from dsmarl.common.lock import DirectoryLocked
from dsmarl.spec import ExperimentSpec, SpecError, dump_spec, load_spec
from dsmarl.spec.plugins import import_plugins
from dsmarl.training.attempt import Attempt, RunFailed
from dsmarl.training.checkpoints import CheckpointError
from dsmarl.training.manifest import describe, machine, same_numbers
from dsmarl.training.methods import check_spec, method_class
from dsmarl.training.plugin_copies import PluginCopyError, check_copies, plan_copies, write_copies
from dsmarl.training.progress import Reporter
from dsmarl.training.run_dir import RunDir
from dsmarl.training.scaling import scale_episodes
from dsmarl.training.trainer import Trainer


class RunInputError(ValueError):
    """The run cannot start as asked (exit code 2): nothing in the run directory is touched."""


class UnresolvableBandWarning(UserWarning):
    """The window N is too small to see an unsafety rate at a band's lower edge."""


def prepare_spec(
    path: str | Path, seed: int | None = None, episodes_scale: float = 1.0
) -> ExperimentSpec:
    """Load a spec file, override its seed, scale its episodes; raise SpecError on bad input
    (its shield's plugins tried on the task's first observations too)."""
    from dsmarl.training.shield_probe import probe_spec_file

    spec = load_spec(path)
    probe_spec_file(spec, path)
    if seed is not None:
        # Validated like the file's own seed (model_copy alone would skip validation).
        spec = type(spec).model_validate({**spec.model_dump(), "seed": seed})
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


def read_run_spec(run_dir: str | Path) -> ExperimentSpec:
    run = RunDir(run_dir)
    if not run.is_run():
        raise RunInputError(f"{run_dir} is not a run directory (no spec.yaml)")
    return run.spec()


def run_status(run_dir: str | Path) -> str | None:
    return RunDir(run_dir).status()


def train(
    spec: ExperimentSpec,
    run_dir: str | Path,
    *,
    resume: bool = False,
    threads: int | None = None,
    reporter: Reporter | None = None,
    device: str = "cpu",
) -> dict[str, Any]:
    """Train `spec` into `run_dir` on the torch `device`; return eval.json's content. Raises
    RunInputError, RunFailed.

    Everything that can be checked is checked before the run directory is created, so a start
    that fails on bad input leaves nothing behind that would block a corrected retry.
    """
    run = RunDir(run_dir)
    import_plugins(spec.plugins, spec.name, {})  # the spec being trained is the caller's own
    try:
        stored, copies = plan_copies(spec)
    except PluginCopyError as error:
        raise RunInputError(str(error)) from None
    spec_text = dump_spec(stored)
    if threads is not None and threads < 1:
        raise RunInputError(f"--threads must be >= 1, got {threads}")
    check_device(device)
    resuming = _existing_run(run, spec, copies, resume)
    if resuming and run.manifest() is not None:
        threads = _resume_threads(threads, run.manifest())
    _warn_unresolvable_band(spec)
    try:
        lock = run.lock().acquire()
    except DirectoryLocked as error:
        raise RunInputError(str(error)) from None
    except OSError as error:
        raise RunInputError(f"cannot create the run directory {run}: {error.strerror}") from None
    try:
        run.remove_temporaries()
        # Again under the lock: the first check may have raced with another writer.
        resuming = _existing_run(run, spec, copies, resume)
        if resuming and run.status() == "finished":
            return run.evaluation()
        return _train_locked(
            spec, spec_text, copies, run, resuming, threads, reporter or Reporter(), device
        )
    finally:
        lock.release()


def _train_locked(
    spec, spec_text, copies, run: RunDir, resuming, threads, reporter, device
) -> dict[str, Any]:
    thread_count = set_threads(threads, spec)
    trainer = Trainer(spec, device)
    if resuming:
        _warn_other_machine(run.manifest() or {})
        try:
            state = run.checkpoints.load_latest()
        except CheckpointError as error:
            manifest = run.manifest() or {}
            run.write_manifest({**manifest, "status": "failed", "error": str(error)})
            raise RunFailed(str(error)) from None
        if state is not None:
            trainer.load_state_dict(state)
    else:
        # spec.yaml next (the plugin copies it names before it): with it, the directory is a
        # run that --resume continues.
        write_copies(run, copies)
        run.write_spec(spec_text)
    run.checkpoints.directory.mkdir(exist_ok=True)
    plugins = {copy.entry: copy.sha256 for copy in copies}
    attempt = Attempt(trainer, run, spec_text, thread_count, plugins, device)
    return attempt.run_to_the_end(reporter)


def check_device(device: str) -> None:
    """RunInputError (exit 2) unless torch can use `device` here."""
    from dsmarl.learners import DeviceError, resolve_device

    try:
        resolve_device(device)
    except DeviceError as error:
        raise RunInputError(str(error)) from None


def _existing_run(run: RunDir, spec: ExperimentSpec, copies, resume: bool) -> bool:
    """True when an existing run is to be resumed; RunInputError when it cannot be."""
    if run.path.exists() and not run.path.is_dir():
        raise RunInputError(f"--out {run} is a file, not a directory; choose another --out")
    if not run.path.exists() or run.holds_only_leftovers():
        return False
    if not run.is_run():
        raise RunInputError(f"{run} exists and is not a dsmarl run directory; choose another --out")
    if not resume:
        raise RunInputError(
            f"{run} already holds a run; pass --resume to continue it, or choose another --out"
        )
    try:
        check_copies(run, copies)
    except PluginCopyError as error:
        raise RunInputError(str(error)) from None
    if not run.spec().same_experiment(spec):
        raise RunInputError(
            f"{run} was started with a different spec (or seed or scale); it cannot be resumed with this one"
        )
    return True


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


def _warn_other_machine(manifest: dict[str, Any]) -> None:
    started_on = manifest.get("machine")
    here = machine()
    if started_on and not same_numbers(started_on, here):
        warnings.warn(
            f"this run started {describe(started_on)}, and continues {describe(here)}: "
            "not bit for bit as it would have where it started (portable mode would be: design §14)",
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
