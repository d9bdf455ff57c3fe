"""The device is the run's, not the experiment's: a run trained on a GPU evaluates, renders,
resumes and reports on a machine without one (design §9).

This machine has no GPU, so the run directory is made as a CUDA run makes it: its spec names
`device: cuda` (as specs did when the device was a spec field), its manifest says cuda, and
every checkpoint's tensors are tagged as CUDA storages, as torch.save writes tensors that lived
on a GPU (a plain torch.load of them fails here, which the test checks first).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
from pathlib import Path

import pytest
import torch
import yaml
from typer.testing import CliRunner

from dsmarl.cli import app
from dsmarl.spec import load_spec
from dsmarl.training import train
from dsmarl.training.run_dir import RunDir
from dsmarl.training.stop_signals import RunInterrupted
from dsmarl.training.trainer import Trainer

pytestmark = pytest.mark.skipif(torch.cuda.is_available(), reason="checks a CPU-only machine")

HERE = Path(__file__).resolve().parent
TINY = HERE / "tiny-ds.yaml"


def _tag_as_cuda(storage):
    return "cuda:0" if storage.device.type == "cpu" else None


def _resave_as_cuda(path: Path) -> None:
    """Write `path` again with every storage tagged cuda:0, as a GPU run's torch.save does, and
    the learner's target-smoothing generator's state a CUDA generator's (seed and offset)."""
    state = torch.load(path, weights_only=False)
    state["learner"]["smoothing_rng"] = torch.tensor(
        list((12345).to_bytes(8, "little")) + [0] * 8, dtype=torch.uint8
    )
    torch.serialization.register_package(-100, _tag_as_cuda, lambda obj, location: None)
    try:
        torch.save(state, path)
    finally:
        torch.serialization._package_registry[:] = [
            entry for entry in torch.serialization._package_registry if entry[1] is not _tag_as_cuda
        ]


def as_a_cuda_run_makes_it(run: Path) -> None:
    spec = yaml.safe_load((run / "spec.yaml").read_text())
    spec["learner"]["device"] = "cuda"
    (run / "spec.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    manifest = json.loads((run / "manifest.json").read_text())
    manifest["device"] = "cuda"
    for attempt in manifest["attempts"]:
        attempt["device"] = "cuda"
    (run / "manifest.json").write_text(json.dumps(manifest, indent=2))
    for checkpoint in (run / "checkpoints").glob("*.pt"):
        _resave_as_cuda(checkpoint)


@pytest.fixture(scope="module")
def cpu_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("device") / "cpu-run"
    train(load_spec(TINY), run, threads=1)
    return run


@pytest.fixture
def cuda_run(cpu_run: Path, tmp_path: Path) -> Path:
    run = tmp_path / "cuda-run"
    shutil.copytree(cpu_run, run)
    as_a_cuda_run_makes_it(run)
    return run


def test_the_files_are_cuda_files(cuda_run: Path):
    with pytest.raises(RuntimeError, match="CUDA"):
        torch.load(cuda_run / "checkpoints" / "policy.pt", weights_only=True)


def test_a_cuda_run_evaluates_and_renders_on_the_cpu(cpu_run: Path, cuda_run: Path, tmp_path):
    runner = CliRunner()
    expected = runner.invoke(app, ["eval", str(cpu_run), "--json"])
    got = runner.invoke(app, ["eval", str(cuda_run), "--json"])
    assert expected.exit_code == got.exit_code == 0, got.output
    same = {k: v for k, v in json.loads(expected.stdout).items() if k != "run"}
    assert {k: v for k, v in json.loads(got.stdout).items() if k != "run"} == same
    notices = [line for line in got.stderr.splitlines() if "learner.device" in line]
    assert len(notices) == 1 and notices[0].startswith("warning: learner.device (cuda)")
    rendered = runner.invoke(app, ["render", str(cuda_run), "--out", str(tmp_path / "a.gif")])
    assert rendered.exit_code == 0, rendered.output
    assert (tmp_path / "a.gif").stat().st_size > 0
    refused = runner.invoke(app, ["eval", str(cuda_run), "--device", "cuda"])
    assert refused.exit_code == 2 and "--device cuda" in refused.output


def test_a_cuda_run_resumes_on_the_cpu_and_records_the_device(tmp_path: Path, monkeypatch):
    step = Trainer.step

    def step_then_signal(self: Trainer):
        rows = step(self)
        if self.counters.windows == 3:
            os.kill(os.getpid(), signal.SIGTERM)
        return rows

    run = tmp_path / "run"
    with monkeypatch.context() as patched:
        patched.setattr(Trainer, "step", step_then_signal)
        with pytest.raises(RunInterrupted):
            train(load_spec(TINY), run, threads=1)
    as_a_cuda_run_makes_it(run)
    with pytest.warns(RuntimeWarning, match="another kind of device"):
        train(load_spec(TINY), run, resume=True, threads=1)
    manifest = RunDir(run).manifest()
    assert manifest["status"] == "finished"
    assert [a["device"] for a in manifest["attempts"]] == ["cuda", "cpu"]


def test_a_cuda_run_reports_on_the_cpu(cuda_run: Path, tmp_path: Path, repo_root: Path):
    from dsmarl.experiments.recipe import load_recipe
    from dsmarl.experiments.report import collect

    recipe = load_recipe(repo_root / "reproduce" / "table1.yaml")
    report = collect(recipe, {"DS-MADDPG": [cuda_run]}, budget="smoke", seeds=[0])
    cell = report.row("DS-MADDPG").cells["final_success"]
    assert cell.values == [RunDir(cuda_run).evaluation()["shielded"]["success_rate"]]
