"""Where runs execute: a local process pool (default) or Ray tasks, with the same numbers.

Each run gets `threads` torch / numba threads, and at most cores // threads runs go at once, so
runs never oversubscribe the cores (oversubscribed OpenMP pools slow small matrix products by
an order of magnitude).  A failed run is recorded with its error and the others go on.
SIGTERM or SIGINT to the driver is passed on to the runs, which save themselves (design §9).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
import time
import traceback
import warnings
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from dsmarl.experiments.run_requests import RunRequest
from dsmarl.training import run_status, train
from dsmarl.training.run_dir import RunDir
from dsmarl.training.stop_signals import (
    SIGNALS,
    RunInterrupted,
    StopSignals,
    ignore_repeated_signals,
)


@dataclass(frozen=True)
class Outcome:
    run_dir: Path
    ok: bool
    error: str | None = None
    interrupted: int | None = None  # the signal that stopped the run (saved, or not started)


# How long a signalled driver waits for its workers to save their runs (a paper-budget
# checkpoint takes seconds); then it kills them, and their last complete checkpoint stays.
STOP_WAIT_S = 120.0
_stopped_by: int | None = None  # in a pool worker: the signal that stopped it; no run starts then
NOT_STARTED = "not started (interrupted)"


def _train_one(request: RunRequest, threads: int) -> Outcome:
    def show(message, category, filename, lineno, file=None, line=None) -> None:
        print(f"warning: {request.run_dir}: {message}", file=sys.stderr, flush=True)

    global _stopped_by
    if _stopped_by is not None:
        return Outcome(request.run_dir, False, NOT_STARTED, _stopped_by)
    warnings.showwarning = show
    try:
        train(request.spec, request.run_dir, resume=True, threads=threads, device=request.device)
        return Outcome(request.run_dir, True)
    except RunInterrupted as stop:
        _stopped_by = stop.signum
        return Outcome(request.run_dir, False, str(stop), stop.signum)
    except Exception as error:  # reported per run; the others go on
        detail = "".join(traceback.format_exception_only(type(error), error)).strip()
        return Outcome(request.run_dir, False, detail)


def _stop_between_runs(signum: int, frame) -> None:
    global _stopped_by
    _stopped_by = _stopped_by or signum


def _init_worker(driver_pid: int) -> None:
    """Pool-worker initializer: die with the driver; stop, not die, on SIGTERM / SIGINT."""
    _die_with_parent(driver_pid)
    # A run in training saves itself on the signal (dsmarl.training.stop_signals); between runs
    # the worker only notes it, and starts no other. A repeat (the driver passes on a signal
    # that a terminal or Slurm sent the worker too) must not end a save half-way.
    ignore_repeated_signals()
    for signum in SIGNALS:
        if signal.getsignal(signum) is not signal.SIG_IGN:
            signal.signal(signum, _stop_between_runs)


def _die_with_parent(driver_pid: int) -> None:
    """The kernel kills this worker when the driver dies (Linux).

    Without it a SIGKILLed `dsmarl reproduce` leaves its workers training, unseen and holding
    their run directories' locks.  The runs they leave are resumable from their checkpoints.
    """
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    PR_SET_PDEATHSIG = 1
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != driver_pid:  # the driver died before prctl took effect
        os._exit(1)


def pending(requests: list[RunRequest]) -> list[RunRequest]:
    """The requests whose run is not finished yet."""
    return [r for r in requests if run_status(r.run_dir) != "finished"]


def _pass_on_to_workers(signum: int) -> None:
    """The driver's first signal, passed on as SIGTERM: it works where SIGINT is ignored."""
    for worker in multiprocessing.active_children():
        if worker.pid is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(worker.pid, signal.SIGTERM)


def run_local(
    requests: list[RunRequest],
    jobs: int,
    threads: int,
    on_done: Callable[[Outcome], None],
    stop: StopSignals | None = None,
) -> list[Outcome]:
    """The runs on a pool of `jobs` processes. With `stop` (the driver's StopSignals), a signal
    is passed on to the workers, which save their runs; runs not started never start."""
    if not requests:
        return []
    stop = stop or StopSignals()
    stop.on_signal = _pass_on_to_workers
    outcomes = []
    # spawn, not fork: a forked child inherits the parent's OpenMP and numba thread pools in
    # an undefined state.
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=jobs, mp_context=context, initializer=_init_worker, initargs=(os.getpid(),)
    )
    futures = {pool.submit(_train_one, r, threads): r for r in requests}
    deadline = None
    try:
        while futures:
            done, _ = wait(futures, timeout=1.0, return_when=FIRST_COMPLETED)
            if stop.received is not None and deadline is None:
                deadline = time.monotonic() + STOP_WAIT_S
                for future in futures:
                    future.cancel()  # those not started never start
            for future in done:
                outcome = _outcome(future, futures.pop(future).run_dir, stop)
                outcomes.append(outcome)
                on_done(outcome)
            if deadline is not None and time.monotonic() > deadline and futures:
                _kill_workers()  # their last complete checkpoints stay
                for request in futures.values():
                    outcomes.append(Outcome(request.run_dir, False, "killed", stop.received))
                break
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return outcomes


def _outcome(future, run_dir: Path, stop: StopSignals) -> Outcome:
    if future.cancelled():
        return Outcome(run_dir, False, NOT_STARTED, stop.received)
    try:
        return future.result()
    except Exception as error:  # the worker itself died
        return Outcome(run_dir, False, f"worker died: {error!r}", stop.received)


def _kill_workers() -> None:
    for worker in multiprocessing.active_children():
        worker.kill()
        worker.join(timeout=10)


def _train_remote(request: RunRequest, threads: int) -> tuple[Outcome, dict[str, bytes]]:
    outcome = _train_one(request, threads)
    return outcome, RunDir(request.run_dir).small_files()


def run_ray(
    requests: list[RunRequest],
    threads: int,
    address: str | None,
    on_done: Callable[[Outcome], None],
    stop: StopSignals | None = None,
) -> list[Outcome]:
    """Each run a Ray task asking for `threads` CPUs; its small files come back to the driver.

    A signal cancels the tasks (ray.cancel): one not started never starts; a running one gets
    Ray's KeyboardInterrupt, delivered as a SIGINT, which the run takes as one: it saves.
    """
    if not requests:
        return []
    with ray_connection(address) as ray:
        return _run_ray_tasks(ray, requests, threads, on_done, stop or StopSignals())


@contextlib.contextmanager
def ray_connection(address: str | None):
    """Ray, connected to the cluster at `address` (a local one for None) for the block; a
    connection made here is closed after it, one already open is left as it was.

    Connect before writing anything: a cluster that cannot be reached must leave no directory.
    """
    try:
        import ray
    except ImportError as error:
        raise RuntimeError("the ray executor needs ray: pip install 'dsmarl[ray]'") from error
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(
            address=address, include_dashboard=False, log_to_driver=False, configure_logging=False
        )
    try:
        yield ray
    finally:
        if started_here:
            ray.shutdown()


def _run_ray_tasks(ray, requests, threads, on_done, stop: StopSignals) -> list[Outcome]:
    task = ray.remote(num_cpus=threads)(_train_remote)
    refs = {task.remote(r, threads): r for r in requests}
    stop.on_signal = lambda signum: [ray.cancel(ref) for ref in list(refs)]
    outcomes = []
    deadline = None
    while refs:
        ready, _ = ray.wait(list(refs), num_returns=1, timeout=1.0)
        if stop.received is not None and deadline is None:
            deadline = time.monotonic() + STOP_WAIT_S
        for ref in ready:
            request = refs.pop(ref)
            try:
                outcome, files = ray.get(ref)
                # The task may have run on another machine: write its small files here.
                RunDir(request.run_dir).write_small_files(files)
            except Exception as error:
                outcome = Outcome(
                    request.run_dir, False, f"ray task failed: {error!r}", stop.received
                )
            outcomes.append(outcome)
            on_done(outcome)
        if deadline is not None and time.monotonic() > deadline:
            for ref, request in refs.items():
                ray.cancel(ref, force=True)
                outcomes.append(Outcome(request.run_dir, False, "killed", stop.received))
            break
    return outcomes


def default_threads(jobs: int, cores: int) -> int:
    return max(1, cores // max(jobs, 1))
