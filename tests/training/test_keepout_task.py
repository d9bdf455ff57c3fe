"""A task with events of its own names and a 3-D action (examples/keepout): it validates, trains
both phases, evaluates and plots with `zone` in every table and file and nothing of the flocking
task's, and a run killed mid-episode resumes to the uninterrupted numbers."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from dsmarl.cli import app
from dsmarl.spec import load_spec
from dsmarl.training import train
from dsmarl.training.run_dir import RunDir
from dsmarl.training.trainer import Trainer

pytest.importorskip("pettingzoo")
pytestmark = pytest.mark.slow  # each test trains for a few seconds

HERE = Path(__file__).resolve().parent
TINY_KEEPOUT = HERE / "tiny-keepout.yaml"
FOREIGN = ("col", "cross", "out_of_arena", "arena")


@pytest.fixture(scope="module")
def keepout_reference(tmp_path_factory) -> Path:
    """tiny-keepout.yaml trained once, uninterrupted, on one thread."""
    run = tmp_path_factory.mktemp("keepout-reference") / "run"
    train(load_spec(TINY_KEEPOUT), run, threads=1)
    return run


def _keys(value) -> set[str]:
    """Every key of a JSON document, at any depth."""
    if isinstance(value, dict):
        return set(value) | {k for item in value.values() for k in _keys(item)}
    if isinstance(value, list):
        return {k for item in value for k in _keys(item)}
    return set()


def test_the_learner_and_the_replay_buffer_are_sized_from_the_task():
    spec = load_spec(TINY_KEEPOUT)
    assert spec.env.events == ("zone",) and spec.env.action_dim == 3
    trainer = Trainer(spec)
    assert trainer.env.action_dim == 3 and trainer.learner.action_dim == 3
    assert trainer.buffer.data["actions"].shape[1:] == (3, 3)  # (agents, force components)
    actions = trainer.learner.act(trainer.observations, sigma=0.3)
    assert actions.shape == (4, 3, 3)


def test_every_file_and_table_names_the_tasks_event_only(keepout_reference: Path, tmp_path):
    run = RunDir(keepout_reference)
    rows = list(run.metric_rows())
    header = set(rows[0])
    assert {"unsafety_rate_zone", "threshold_zone"} <= header
    assert not [key for key in header if any(word in key for word in FOREIGN)]
    assert {row["mode"] for row in rows} == {"terminate", "intervene"}
    assert len({row["threshold_zone"] for row in rows}) > 1  # Eq. (1) moved it
    assert any(float(row["unsafety_rate_zone"]) > 0 for row in rows)
    evaluation = json.loads((keepout_reference / "eval.json").read_text())
    assert "unsafety_rate_zone" in evaluation["shielded"] and set(evaluation["thresholds"]) == {
        "zone"
    }
    assert not [key for key in _keys(evaluation) if any(word in key for word in FOREIGN)]
    result = CliRunner().invoke(app, ["eval", str(keepout_reference), "--episodes", "10"])
    assert result.exit_code == 0, result.output
    assert "zone" in result.output
    assert not [word for word in FOREIGN if word in result.output]
    plots = CliRunner().invoke(app, ["plot", str(keepout_reference), "--out", str(tmp_path)])
    assert plots.exit_code == 0, plots.output
    assert list(tmp_path.glob("*.png"))


def test_killed_mid_episode_then_resumed_gives_the_uninterrupted_numbers(
    keepout_reference: Path, killed_mid_episode, tmp_path: Path
):
    killed_mid_episode(TINY_KEEPOUT, tmp_path / "run", keepout_reference)


def test_a_reproduction_of_the_task_reports_nothing_of_another_tasks(tmp_path):
    recipe = HERE / "tiny-keepout-recipe.yaml"
    result = CliRunner().invoke(
        app, ["reproduce", str(recipe), "--budget", "test", "--out", str(tmp_path)]
    )
    assert result.exit_code == 0, result.output
    report = tmp_path / "test" / "tiny-keepout"
    files = ["report.md", "report.csv", "report.json", "runs.json", "marl_eval.json"]
    foreign = re.compile(r"\b(col|cross|out_of_arena)\b|unsafety_rate_(col|cross)")
    for name in files:
        assert not foreign.search((report / name).read_text(encoding="utf-8")), name
    assert (report / "keepout-thresholds.png").is_file()  # the threshold of `zone`, over training
