"""One writer per directory: an exclusive `flock` held for the life of the writing process.

The kernel releases a `flock` when its holder dies, however it dies, so a run killed with
SIGKILL is free to resume at once; there is no stale lock to clean up.  The lock file holds the
holder's pid and start time, to name it when a second writer is refused.
"""

from __future__ import annotations

import fcntl
import json
import os
from datetime import datetime, timezone
from pathlib import Path

LOCK_NAME = ".lock"


class DirectoryLocked(RuntimeError):
    """Another live process writes this directory."""


class DirectoryLock:
    """`with DirectoryLock(path):` - hold `path/.lock` exclusively, or raise DirectoryLocked."""

    def __init__(self, directory: str | Path, what: str = "directory") -> None:
        self.directory = Path(directory)
        self.path = self.directory / LOCK_NAME
        self.what = what
        self._fd: int | None = None

    def acquire(self) -> DirectoryLock:
        self.directory.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise DirectoryLocked(
                f"{self.directory} is in use: another process writes this {self.what} "
                f"({holder(self.path)}); wait for it to finish or stop it"
            ) from None
        holder_text = json.dumps(
            {
                "pid": os.getpid(),
                "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            }
        )
        os.ftruncate(fd, 0)
        os.pwrite(fd, holder_text.encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> DirectoryLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def holder(lock_path: Path) -> str:
    """'pid 123, started 2026-12-14T23:59:00+00:00' from a lock file, or what is known."""
    try:
        data = json.loads(Path(lock_path).read_text() or "{}")
        return f"pid {data['pid']}, started {data['started']}"
    except (OSError, ValueError, KeyError):
        return "holder unknown"
