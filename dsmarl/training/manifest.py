"""manifest.json: what a run was made of (versions, seed, threads, host, commit) and its status."""

from __future__ import annotations

import hashlib
import os
import platform
import socket
import subprocess
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

from dsmarl import __version__

PACKAGES = ("numpy", "numba", "torch", "pydantic", "scipy")


def now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def free_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def git_commit() -> str | None:
    root = Path(__file__).resolve().parents[2]
    try:
        result = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=5
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return result.stdout.strip() or None if result.returncode == 0 else None


def spec_hash(spec_text: str) -> str:
    return hashlib.sha256(spec_text.encode("utf-8")).hexdigest()[:16]


def new_manifest(spec_text: str, seed: int, threads: int, device: str) -> dict[str, Any]:
    versions = {"dsmarl": __version__, "python": platform.python_version()}
    for package in PACKAGES:
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return {
        "status": "running",
        "spec_hash": spec_hash(spec_text),
        "seed": seed,
        "threads": {"torch": threads, "numba": threads},
        "device": device,
        "versions": versions,
        "git_commit": git_commit(),
        "host": socket.gethostname(),
        "platform": platform.platform(),
        "started": now(),
        "finished": None,
        "wall_time_s": 0.0,
        "attempts": [],
        "error": None,
    }
