"""Training on a PettingZoo task (MPE's simple_spread, design §15): the same trainer, methods,
evaluation, checkpoints and resume as the flocking task, on B copies of the ParallelEnv."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from dsmarl.cli import app
from dsmarl.spec import load_spec
from dsmarl.training import train
from dsmarl.training.run_dir import RunDir

pytest.importorskip("mpe2")
# Every test here trains on MPE (a few seconds each): the full suite runs them.
pytestmark = pytest.mark.slow

HERE = Path(__file__).resolve().parent
TINY_MPE = HERE / "tiny-mpe-ds.yaml"


@pytest.fixture(scope="module")
def mpe_reference(tmp_path_factory) -> Path:
    """tiny-mpe-ds.yaml trained once, uninterrupted, on one thread."""
    run = tmp_path_factory.mktemp("mpe-reference") / "run"
    train(load_spec(TINY_MPE), run, threads=1)
    return run


def test_a_pettingzoo_run_trains_both_phases_and_adapts_its_threshold(mpe_reference: Path):
    run = RunDir(mpe_reference)
    rows = [
        {key: value if key == "mode" or value == "" else float(value) for key, value in row.items()}
        for row in run.metric_rows()
    ]
    assert [row["episodes"] for row in rows] == list(range(10, 81, 10))
    assert {row["mode"] for row in rows} == {"terminate", "intervene"}
    assert len({row["threshold_cross"] for row in rows}) > 1  # Eq. (1) moved it
    # MPE's event only, and nothing of the flocking task's: no col, no out_of_arena
    assert {"unsafety_rate_cross", "threshold_cross"} <= set(rows[0])
    assert not any(("col" in key or "arena" in key) for key in rows[0])
    assert any(row["shield_termination_rate"] > 0 for row in rows[:4])
    assert any(row["intervention_rate"] > 0 for row in rows[4:])
    evaluation = run.evaluation()
    assert evaluation["shielded"]["episodes"] == 20 and evaluation["shield_kind"] == "dynamic"
    assert evaluation["shielded"]["mean_length"] == 25.0  # MPE's episodes end at max_cycles
    assert set(evaluation["thresholds"]) == {"cross"}


def test_a_signal_mid_episode_then_resume_gives_the_uninterrupted_numbers(
    mpe_reference: Path, killed_mid_episode, tmp_path: Path
):
    """The checkpoint lands mid-episode in every copy: resume replays each copy's actions from
    its episode's seed (VecParallelEnv.set_state)."""
    killed_mid_episode(TINY_MPE, tmp_path / "run", mpe_reference)


def test_sigkill_then_resume_gives_the_uninterrupted_numbers(
    mpe_reference: Path, numbers, tmp_path: Path
):
    run = tmp_path / "killed"
    command = [sys.executable, "-m", "dsmarl", "train", str(TINY_MPE), "--out", str(run)]
    process = subprocess.Popen(
        [*command, "--threads", "1", "--quiet"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    checkpoint = run / "checkpoints" / "latest.pt"
    deadline = time.monotonic() + 600
    while not checkpoint.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert process.poll() is None, "the run ended before it could be killed"
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert RunDir(run).manifest()["status"] == "running"
    resumed = subprocess.run(
        [*command, "--threads", "1", "--quiet", "--resume"], capture_output=True, text=True
    )
    assert resumed.returncode == 0, resumed.stderr
    assert numbers(run) == numbers(mpe_reference)


def test_dsmarl_eval_and_render_read_the_run(mpe_reference: Path, tmp_path):
    from PIL import Image

    runner = CliRunner()
    evaluated = runner.invoke(app, ["eval", str(mpe_reference), "--episodes", "10"])
    assert evaluated.exit_code == 0, evaluated.output
    assert "success_rate" in evaluated.output
    gif = tmp_path / "a.gif"
    rendered = runner.invoke(app, ["render", str(mpe_reference), "--out", str(gif)])
    assert rendered.exit_code == 0, rendered.output
    with Image.open(gif) as image:  # MPE's own renderer: the reset's frame, then one per step
        assert image.size == (700, 700) and image.n_frames > 10


POINTS = HERE.parent / "spec" / "pettingzoo_envs.py"
POINT_SPEC = """\
spec_version: 1
name: points-run
env:
  kind: pettingzoo
  factory: envs/points_env.py:make
  num_envs: 2
  observation: {position: [0, 2], velocity: [2, 4]}
  action_map: force
  motion: {dt: 0.1, damping: 0.5, sensitivity: 1.0, mass: 1.0}
  outcomes: {events: {cross: touch}, success: home}
learner: {batch_size: 8, warmup: 16, update_every: 4, hidden_sizes: [8]}
shield:
  kind: none
  categories:
    - {name: cross, metric: agent_clearance, threshold: {initial: 0.2}}
  window: 2
schedule:
  - {mode: none, episodes: 6}
evaluation: {episodes: 4, every_windows: 0}
"""


def test_a_factory_file_is_copied_into_the_run_which_works_moved_and_only_when_trusted(
    tmp_path: Path, monkeypatch
):
    import shutil

    (tmp_path / "project" / "envs").mkdir(parents=True)
    shutil.copy(POINTS, tmp_path / "project" / "envs" / "points_env.py")
    (tmp_path / "project" / "points.yaml").write_text(POINT_SPEC)
    run = tmp_path / "project" / "run"
    train(load_spec(tmp_path / "project" / "points.yaml"), run, threads=1)
    stored = (run / "spec.yaml").read_text()
    assert "factory: plugins/points_env.py:make" in stored and str(tmp_path) not in stored
    manifest = RunDir(run).manifest()
    assert list(manifest["plugins"]) == ["plugins/points_env.py"]
    assert (run / "plugins" / "points_env.py").read_bytes() == POINTS.read_bytes()

    moved = tmp_path / "elsewhere" / "run"
    shutil.move(run, moved)
    shutil.rmtree(tmp_path / "project")  # the run needs nothing it does not hold
    monkeypatch.chdir(tmp_path)
    command = [sys.executable, "-m", "dsmarl", "eval", str(moved), "--episodes", "2"]
    environ = {k: v for k, v in os.environ.items() if k != "DSMARL_TRUST_PLUGINS"}
    refused = subprocess.run(command, capture_output=True, text=True, env=environ)
    assert refused.returncode == 2
    assert "field env.factory" in refused.stderr and "--trust-plugins" in refused.stderr
    monkeypatch.setenv("DSMARL_TRUST_PLUGINS", "1")
    trusted = CliRunner().invoke(app, command[3:])
    assert trusted.exit_code == 0, trusted.output
    assert "success_rate" in trusted.output


def test_storing_the_proposal_trains_on_a_pettingzoo_task(tmp_path: Path, tiny_spec, change):
    """intervene_stores: proposed on specs/mpe-spread/ds-maddpg.yaml, with the penalty a
    PettingZoo task must name (it has no crash penalty; design §5), at a tiny budget."""
    spec_text = (HERE.parents[1] / "specs/mpe-spread/ds-maddpg.yaml").read_text()
    spec_text = spec_text.replace(
        "  window: 250\n", "  window: 250\n  intervene_stores: proposed\n  proposal_penalty: 25.0\n"
    )
    spec_file = tmp_path / "ds-maddpg-proposed.yaml"
    spec_file.write_text(spec_text)
    spec = load_spec(spec_file)
    tiny = load_spec(TINY_MPE)  # its budget: 4 copies, 40 + 40 episodes, windows of 10
    spec = change(
        spec, env={"num_envs": 4}, learner=tiny.learner.model_dump(),
        shield={"window": 10}, schedule=[p.model_dump() for p in tiny.schedule],
        evaluation=tiny.evaluation.model_dump(),
    )  # fmt: skip
    assert spec.shield.intervene_stores == "proposed"
    train(spec, tmp_path / "run", threads=1)
    rows = RunDir(tmp_path / "run").metric_rows()
    assert {row["mode"] for row in rows} == {"terminate", "intervene"}
    assert any(float(row["intervention_rate"]) > 0 for row in rows if row["mode"] == "intervene")
    assert RunDir(tmp_path / "run").evaluation()["shielded"]["episodes"] == 20
    # Without the penalty: under stop_target continue the proposal leads to what happened (c
    # 0); absorbing needs one, and the same spec is refused, naming the field (exit 2).
    without = spec_text.replace("  proposal_penalty: 25.0\n", "")
    spec_file.write_text(without)
    assert CliRunner().invoke(app, ["spec", "validate", str(spec_file)]).exit_code == 0
    assert load_spec(spec_file).absorbed_proposal_penalty == 0.0
    spec_file.write_text(
        without.replace("  window: 250\n", "  window: 250\n  stop_target: absorbing\n")
    )
    refused = CliRunner().invoke(app, ["spec", "validate", str(spec_file)])
    assert refused.exit_code == 2 and "shield.proposal_penalty" in refused.output


def test_a_spec_version_2_run_resumes_to_the_uninterrupted_numbers(
    killed_mid_episode, tmp_path: Path
):
    """Under stop_target continue a termination's row reads the lowest reward the run has seen
    so far: a resumed run must restore it from its checkpoint to give the same numbers."""
    spec_path = HERE / "tiny-mpe-ds-v2.yaml"
    assert load_spec(spec_path).shield.stop_target == "continue"
    reference = tmp_path / "reference"
    train(load_spec(spec_path), reference, threads=1)
    rows = RunDir(reference).metric_rows()
    assert all(float(row["shield_termination_rate"]) > 0 for row in rows[5:])
    killed_mid_episode(spec_path, tmp_path / "run", reference)
