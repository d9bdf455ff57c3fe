"""Where runs execute: a local process pool (default) or Ray tasks, with the same numbers.

Each run gets `threads` torch / numba threads, and at most cores // threads runs go at once, so
runs never oversubscribe the cores (oversubscribed OpenMP pools slow small matrix products by
an order of magnitude).  A failed run is recorded with its error and the others go on.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import traceback
import warnings
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from dsmarl.common.files import atomic_write_bytes
from dsmarl.experiments.run_requests import RunRequest
from dsmarl.training import run_status, train
from dsmarl.training.run_dir import SMALL_FILES


@dataclass(frozen=True)
class Outcome:
    run_dir: Path
    ok: bool
    error: str | None = None


def _train_one(request: RunRequest, threads: int) -> Outcome:
    def show(message, category, filename, lineno, file=None, line=None) -> None:
        print(f"warning: {request.run_dir}: {message}", file=sys.stderr, flush=True)

    warnings.showwarning = show
    try:
        train(request.spec, request.run_dir, resume=True, threads=threads)
        return Outcome(request.run_dir, True)
    except Exception as error:  # reported per run; the others go on
        detail = "".join(traceback.format_exception_only(type(error), error)).strip()
        return Outcome(request.run_dir, False, detail)


def _die_with_parent(driver_pid: int) -> None:
    """Pool-worker initializer: the kernel kills this worker when the driver dies (Linux).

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


def run_local(
    requests: list[RunRequest], jobs: int, threads: int, on_done: Callable[[Outcome], None]
) -> list[Outcome]:
    if not requests:
        return []
    outcomes = []
    # spawn, not fork: a forked child inherits the parent's OpenMP and numba thread pools in
    # an undefined state.
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=jobs,
        mp_context=context,
        initializer=_die_with_parent,
        initargs=(os.getpid(),),
    ) as pool:
        futures = {pool.submit(_train_one, r, threads): r for r in requests}
        while futures:
            done, _ = wait(futures, return_when=FIRST_COMPLETED)
            for future in done:
                request = futures.pop(future)
                try:
                    outcome = future.result()
                except Exception as error:  # the worker itself died
                    outcome = Outcome(request.run_dir, False, f"worker died: {error!r}")
                outcomes.append(outcome)
                on_done(outcome)
    return outcomes


def _train_remote(request: RunRequest, threads: int) -> tuple[Outcome, dict[str, bytes]]:
    outcome = _train_one(request, threads)
    files = {}
    for name in SMALL_FILES:
        path = request.run_dir / name
        if path.exists():
            files[name] = path.read_bytes()
    return outcome, files


def run_ray(
    requests: list[RunRequest],
    threads: int,
    address: str | None,
    on_done: Callable[[Outcome], None],
) -> list[Outcome]:
    """Each run a Ray task asking for `threads` CPUs; its small files come back to the driver."""
    try:
        import ray
    except ImportError as error:
        raise RuntimeError("the ray executor needs ray: pip install 'dsmarl[ray]'") from error
    if not requests:
        return []
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(
            address=address, include_dashboard=False, log_to_driver=False, configure_logging=False
        )
    try:
        task = ray.remote(num_cpus=threads)(_train_remote)
        refs = {task.remote(r, threads): r for r in requests}
        outcomes = []
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                request = refs.pop(ref)
                try:
                    outcome, files = ray.get(ref)
                    # The task may have run on another machine: write its small files here.
                    for name, payload in files.items():
                        atomic_write_bytes(request.run_dir / name, payload)
                except Exception as error:
                    outcome = Outcome(request.run_dir, False, f"ray task failed: {error!r}")
                outcomes.append(outcome)
                on_done(outcome)
        return outcomes
    finally:
        if started_here:
            ray.shutdown()


def default_threads(jobs: int, cores: int) -> int:
    return max(1, cores // max(jobs, 1))
