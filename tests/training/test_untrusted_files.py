"""A policy.pt or checkpoint from elsewhere cannot run code: one that would is refused, unread."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch
from typer.testing import CliRunner

from dsmarl.cli import app
from dsmarl.training.checkpoints import UnsafeFileError, read_tensor_file
from dsmarl.training.run_dir import RunDir

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
TINY = HERE / "tiny-ds.yaml"


class CreatesAFile:
    """Unpickling this calls open(marker, "w"): code of the file's own, run by the reader."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


@pytest.fixture
def copied_run(tiny_reference: Path, tmp_path: Path) -> Path:
    run = tmp_path / "downloaded"
    shutil.copytree(tiny_reference, run)
    return run


def _with_payload(path: Path, marker: Path) -> None:
    """Add a pickled callable to a file as a tampered download would."""
    saved = torch.load(path, weights_only=True)
    saved["extra"] = CreatesAFile(marker)
    torch.save(saved, path)


def test_a_policy_carrying_a_pickled_callable_is_refused_and_never_runs(
    copied_run: Path, tmp_path: Path
):
    marker = tmp_path / "ran"
    _with_payload(RunDir(copied_run).policy_file, marker)
    result = CliRunner().invoke(app, ["eval", str(copied_run), "--episodes", "2"])
    assert result.exit_code == 2, result.output
    message = " ".join(result.output.split())
    # The callable's pickled name is the Python version's (io.open, builtins.open): the one the
    # file holds, as torch reads it.
    [name] = torch.serialization.get_unsafe_globals_in_checkpoint(RunDir(copied_run).policy_file)
    assert name.endswith(".open")
    assert (
        f"{RunDir(copied_run).policy_file} is refused: reading it would unpickle {name}" in message
    )
    assert not marker.exists()


def test_a_checkpoint_carrying_a_pickled_callable_is_refused_on_resume_and_never_runs(
    copied_run: Path, tmp_path: Path
):
    marker = tmp_path / "ran"
    latest = RunDir(copied_run).checkpoints.latest
    _with_payload(latest, marker)
    run = RunDir(copied_run)
    run.write_manifest({**run.manifest(), "status": "interrupted"})  # so that resume reads it
    manifest = run.manifest_file.read_bytes()
    result = CliRunner().invoke(
        app, ["train", str(TINY), "--out", str(copied_run), "--resume", "--quiet"]
    )
    assert result.exit_code == 2, result.output
    assert f"{latest} is refused" in " ".join(result.output.split())
    assert not marker.exists()
    assert RunDir(copied_run).manifest_file.read_bytes() == manifest  # nothing written


def test_a_checkpoint_round_trips_through_weights_only_loading(copied_run: Path):
    state = read_tensor_file(RunDir(copied_run).checkpoints.latest, "checkpoint")
    buffer = state["buffer"]["data"]
    assert type(buffer["obs"]).__name__ == "ndarray" and buffer["obs"].dtype == "float32"
    assert buffer["terminal"].dtype == bool
    assert isinstance(state["rng"]["state"]["state"], int)  # a 128-bit PCG64 state, exact
    with pytest.raises(UnsafeFileError):
        torch.save({"counters": {}, "x": CreatesAFile(copied_run / "ran")}, copied_run / "x.pt")
        read_tensor_file(copied_run / "x.pt", "checkpoint")
    assert not (copied_run / "ran").exists()


def test_every_committed_policy_loads_with_weights_only():
    policies = sorted((ROOT / "docs" / "results").glob("*/*/checkpoints/policy.pt"))
    assert len(policies) > 40
    for path in policies:
        saved = torch.load(path, weights_only=True)
        assert set(saved) <= {"learner", "thresholds", "method"} and "learner" in saved, path
