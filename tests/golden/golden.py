"""Golden numbers: tiny runs whose metrics.csv and eval.json are pinned bit for bit.

A change that is not meant to change a number must leave these files as they are; one that is
meant to regenerates them in the same commit and says so:

    python tests/golden/golden.py   # retrains every golden run, rewrites expected/<cpu kind>/

The numbers depend on the numerical libraries and on the kind of CPU (its float32 kernels), so
those that made them are recorded beside them and the test skips, saying what differs, elsewhere.
"""

from __future__ import annotations

import csv
import json
import platform
import sys
import tempfile
from importlib import metadata
from pathlib import Path

HERE = Path(__file__).resolve().parent
SPECS = HERE / "specs"
EXPECTED_ROOT = HERE / "expected"
PINNED_PACKAGES = ("numpy", "numba", "torch")
WALL_TIME = "wall_time_s"  # the one column that differs between identical runs
THREADS = 1


def machine_kind() -> str:
    """expected/<this>/: one set of golden numbers per kind of CPU, e.g. rocketlake-AVX512."""
    from dsmarl.training.manifest import machine

    here = machine()
    return f"{here['llvm_host_cpu']}-{here['torch_cpu_capability']}"


def expected_dir() -> Path:
    return EXPECTED_ROOT / machine_kind()


def golden_names() -> list[str]:
    return sorted(path.stem for path in SPECS.glob("*.yaml"))


def current_versions() -> dict[str, str]:
    """Library versions and the CPU kind: float32 kernels differ between CPU kinds."""
    from dsmarl.training.manifest import machine

    versions = {"python": platform.python_version()}
    versions.update({name: metadata.version(name) for name in PINNED_PACKAGES})
    here = machine()
    versions["llvm_host_cpu"] = here["llvm_host_cpu"]
    versions["torch_cpu_capability"] = here["torch_cpu_capability"]
    return versions


def train_golden(name: str, run_dir: Path) -> Path:
    from dsmarl.spec import load_spec
    from dsmarl.training import train

    train(load_spec(SPECS / f"{name}.yaml"), run_dir, threads=THREADS)
    return run_dir


def read_metrics(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


def record() -> None:
    """Train every golden run and write its metrics.csv (less wall time) and eval.json."""
    expected = expected_dir()
    expected.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as scratch:
        for name in golden_names():
            run = train_golden(name, Path(scratch) / name)
            target = expected / name
            target.mkdir(exist_ok=True)
            rows = read_metrics(run / "metrics.csv")
            columns = [c for c in rows[0] if c != WALL_TIME]
            with open(target / "metrics.csv", "w", newline="") as file:
                writer = csv.DictWriter(
                    file, fieldnames=columns, extrasaction="ignore", lineterminator="\n"
                )
                writer.writeheader()
                writer.writerows(rows)
            (target / "eval.json").write_text((run / "eval.json").read_text())
            print(f"recorded {name}: {len(rows)} windows")
    (expected / "versions.json").write_text(json.dumps(current_versions(), indent=2) + "\n")


if __name__ == "__main__":
    sys.path.insert(0, str(HERE.parents[1]))
    record()
