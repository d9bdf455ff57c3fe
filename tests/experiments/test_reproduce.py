"""`dsmarl reproduce` end to end on a tiny recipe: report, figures, resume, Ray = local."""

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from optional_packages import mpe_marked
from rich.console import Console
from typer.testing import CliRunner

from dsmarl.cli import app
from dsmarl.experiments.recipe import load_recipe
from dsmarl.experiments.reproduce import reproduce
from dsmarl.experiments.run_requests import expand
from dsmarl.spec import SpecError, load_spec

HERE = Path(__file__).resolve().parent
RECIPE = HERE / "tiny-recipe.yaml"


def _eval_files(root: Path) -> dict[str, dict]:
    return {p.parent.name: json.loads(p.read_text()) for p in sorted(root.glob("test/*/eval.json"))}


@pytest.fixture(scope="module")
def local_runs(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("local")
    result = reproduce(str(RECIPE), budget="test", jobs=2, out=out)
    assert not result.failed
    return out


@pytest.mark.slow  # trains or starts processes: the full suite runs it
def test_reproduce_writes_runs_report_and_figures(local_runs: Path):
    evals = _eval_files(local_runs)
    assert sorted(evals) == ["tiny-ds-s0", "tiny-ds-s1", "tiny-maddpg-s0", "tiny-maddpg-s1"]
    report_dir = local_runs / "test" / "tiny"
    for name in (
        "report.md",
        "report.csv",
        "report.json",
        "runs.json",
        "figtiny.png",
        "figtiny.pdf",
    ):
        assert (report_dir / name).exists(), name
    report = json.loads((report_dir / "report.json").read_text())
    assert "MADDPG + execution shield" in json.dumps(report)
    assert len(list((local_runs / "test" / "execution-shield").glob("*.json"))) == 2
    # The budget drops each finished run's full checkpoint; what the report read is policy.pt.
    for name in evals:
        checkpoints = local_runs / "test" / name / "checkpoints"
        assert not (checkpoints / "latest.pt").exists() and (checkpoints / "policy.pt").exists()
        spec = (local_runs / "test" / name / "spec.yaml").read_text()
        assert "keep_final_checkpoint: false" in spec


@pytest.mark.slow  # trains or starts processes: the full suite runs it
def test_a_second_reproduce_trains_nothing(local_runs: Path):
    before = {p: p.stat().st_mtime_ns for p in local_runs.glob("test/*/metrics.csv")}
    reproduce(str(RECIPE), budget="test", jobs=2, out=local_runs)
    after = {p: p.stat().st_mtime_ns for p in local_runs.glob("test/*/metrics.csv")}
    assert before == after


@pytest.mark.slow  # trains or starts processes: the full suite runs it
def test_only_training_needs_the_budget_lock(local_runs: Path, tmp_path: Path):
    """With every run finished, a report is written while another reproduction trains there."""
    from dsmarl.common.lock import DirectoryLock

    log = local_runs / "test" / "reproduce-log.json"
    entries = json.loads(log.read_text())
    report = local_runs / "test" / "tiny" / "report.md"
    report.unlink()
    with DirectoryLock(local_runs / "test", "reproduction"):
        reproduce(str(RECIPE), budget="test", jobs=2, out=local_runs)
        assert report.exists()
        assert json.loads(log.read_text()) == entries  # it trained nothing: no invocation
        with pytest.raises(ValueError, match="is in use"):
            reproduce(str(RECIPE), budget="test", jobs=2, out=local_runs, seeds=3)


@pytest.mark.slow  # trains or starts processes: the full suite runs it
def test_report_command_prints_the_table_again(local_runs: Path):
    result = CliRunner().invoke(app, ["report", str(local_runs / "test" / "tiny")])
    assert result.exit_code == 0, result.output
    assert "DS-MADDPG" in result.output


@pytest.mark.slow  # trains or starts processes: the full suite runs it
def test_interrupted_reproduce_finishes_only_what_was_left(local_runs: Path, tmp_path: Path):
    out = tmp_path / "interrupted"
    command = [
        sys.executable,
        "-m",
        "dsmarl",
        "reproduce",
        str(RECIPE),
        "--budget",
        "test",
        "--jobs",
        "1",
        "--out",
        str(out),
        "--rows",
        "MADDPG",  # one row's two seeds: killed after the first, the second is what is left
    ]
    process = subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    first = out / "test" / "tiny-maddpg-s0" / "eval.json"
    deadline = time.monotonic() + 180
    while not first.exists() and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.1)
    assert process.poll() is None, "reproduce ended before it could be interrupted"
    os.killpg(process.pid, signal.SIGKILL)  # the driver and its workers
    process.wait()
    # Finished = the manifest says so (a run killed between writing eval.json and marking its
    # manifest finished is resumed, and evaluates again to the same numbers).
    finished_before = {
        p.parent.name: p.stat().st_mtime_ns
        for p in out.glob("test/*/eval.json")
        if json.loads((p.parent / "manifest.json").read_text())["status"] == "finished"
    }
    assert len(finished_before) < 2

    result = reproduce(str(RECIPE), budget="test", jobs=1, out=out, rows=["MADDPG"])
    assert not result.failed
    finished_after = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("test/*/eval.json")}
    assert sorted(finished_after) == ["tiny-maddpg-s0", "tiny-maddpg-s1"]
    for name, stamp in finished_before.items():
        assert finished_after[name] == stamp  # not trained again
    local = _eval_files(local_runs)
    assert _eval_files(out) == {name: local[name] for name in finished_after}  # same numbers


@pytest.mark.slow  # trains or starts processes: the full suite runs it
def test_ray_executor_gives_the_local_numbers(local_runs: Path, tmp_path: Path):
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    # One row's two seeds, one per Ray worker: what the executor does, at half the training.
    result = reproduce(
        str(RECIPE), budget="test", jobs=2, executor="ray", out=out, rows=["DS-MADDPG"]
    )
    assert not result.failed
    trained = _eval_files(out)
    assert sorted(trained) == ["tiny-ds-s0", "tiny-ds-s1"]
    assert trained == {name: _eval_files(local_runs)[name] for name in trained}


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('op: "<"', 'op: "<="', r"line \d+.*claims\[0\]\.op"),
        ("tiny-maddpg.yaml", "nope.yaml", r"rows\[0\]\.spec.*not found"),
        ("policy: MADDPG", "policy: MADPG", "no row labelled 'MADPG'"),
        (  # an execution-shield row trained nothing: it has no total unsafety
            "left: {row: DS-MADDPG",
            "left: {row: MADDPG + execution shield",
            r"claims\[0\]\.left\.column.*has no total_unsafety",
        ),
        ("label: MADDPG\n", "label: MADDPG, plain\n", r"rows\[0\]\.label.*has a comma"),
        (
            "label: MADDPG + execution shield",
            "label: MADDPG",
            r"execution_shield_rows\[0\]\.label.*already the label",
        ),
    ],
)
def test_a_bad_recipe_is_reported_with_its_line(tmp_path: Path, old: str, new: str, message: str):
    bad = tmp_path / "bad.yaml"
    text = RECIPE.read_text()
    assert old in text
    bad.write_text(text.replace(old, new))
    with pytest.raises(SpecError, match=message):
        load_recipe(bad)


@pytest.mark.slow  # trains or starts processes: the full suite runs it
def test_a_failed_run_is_reported_and_the_others_finish(tmp_path: Path):
    recipe = tmp_path / "recipe.yaml"
    text = RECIPE.read_text().replace(
        "spec: tiny-maddpg.yaml", f"spec: {HERE / 'tiny-broken.yaml'}"
    )
    text = text.replace(
        "spec: ../training/tiny-ds.yaml", f"spec: {HERE.parent / 'training' / 'tiny-ds.yaml'}"
    )
    recipe.write_text(text.replace("seeds: [0, 1]", "seeds: [0]"))
    out = tmp_path / "out"
    result = CliRunner().invoke(
        app, ["reproduce", str(recipe), "--budget", "test", "--jobs", "2", "--out", str(out)]
    )
    assert result.exit_code == 1
    assert "failed" in result.output and "non-finite" in " ".join(result.output.split())
    assert (out / "test" / "tiny-ds-s0" / "eval.json").exists()  # the other run finished
    report = json.loads((out / "test" / "tiny" / "report.json").read_text())
    assert "missing" in json.dumps(report)  # the failed row is reported, not dropped


def _children(pid: int) -> list[int]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow  # trains or starts processes: the full suite runs it
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_workers_die_with_a_sigkilled_driver_and_their_runs_resume(tmp_path: Path):
    recipe = tmp_path / "long.yaml"
    text = (
        RECIPE.read_text()
        .replace("test: {episodes_scale: 1.0", "long: {episodes_scale: 100.0")
        .replace("tiny-maddpg.yaml", str(HERE / "tiny-maddpg.yaml"))
    )
    recipe.write_text(
        text.replace("../training/tiny-ds.yaml", str(HERE.parent / "training" / "tiny-ds.yaml"))
    )
    out = tmp_path / "runs"
    args = ["reproduce", str(recipe), "--budget", "long", "--jobs", "2", "--threads", "1"]
    driver = subprocess.Popen(
        [sys.executable, "-m", "dsmarl", *args, "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while len(list(out.glob("long/*/manifest.json"))) < 2:
        assert driver.poll() is None and time.monotonic() < deadline
        time.sleep(0.1)
    workers = _children(driver.pid)
    assert len(workers) >= 2
    os.kill(driver.pid, signal.SIGKILL)
    driver.wait()
    deadline = time.monotonic() + 10
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in workers), "pool workers outlived their driver"
    # Their runs were left resumable: a rerun of the reproduction takes them up again.
    for manifest in out.glob("long/*/manifest.json"):
        assert json.loads(manifest.read_text())["status"] == "running"


@pytest.mark.slow  # trains or starts processes: the full suite runs it
def test_a_rerun_prints_its_plan_to_stderr_and_its_table_to_stdout(local_runs: Path):
    result = subprocess.run(
        [sys.executable, "-m", "dsmarl", "reproduce", str(RECIPE), "--budget", "test",
         "--out", str(local_runs)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "4 runs at budget 'test': 4 finished, 0 to train" in result.stderr
    assert "DS-MADDPG" in result.stdout and "runs at budget" not in result.stdout


def test_dry_run_prints_the_plan_and_trains_nothing(tmp_path: Path):
    runner = CliRunner()
    result = runner.invoke(
        app, ["reproduce", str(RECIPE), "--budget", "test", "--out", str(tmp_path), "--dry-run",
              "--rows", "MADDPG", "--jobs", "1"],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "0 finished, 2 to train" in result.output and "2 not selected by --rows" in result.output
    assert "estimated wall time" in result.output
    assert "train MADDPG, seed 1" in result.output
    assert not any(tmp_path.iterdir())


@pytest.mark.slow  # trains or starts processes: the full suite runs it
def test_a_finished_run_of_another_spec_is_refused_not_reported_as_the_rows(
    local_runs: Path, tmp_path: Path
):
    """A default changed after a run finished: the old run must not pass for the new spec's."""
    import shutil

    shutil.copytree(local_runs / "test" / "tiny-ds-s0", tmp_path / "test" / "tiny-maddpg-s0")
    before = (tmp_path / "test" / "tiny-maddpg-s0" / "metrics.csv").read_bytes()
    result = CliRunner().invoke(
        app, ["reproduce", str(RECIPE), "--budget", "test", "--out", str(tmp_path), "--jobs", "1"]
    )
    assert result.exit_code == 2, result.output
    message = " ".join(result.output.split())
    assert "tiny-maddpg-s0" in message and "hold runs of another spec" in message
    assert "shield.kind: 'dynamic' there, 'none' in the recipe" in message
    assert sorted(p.name for p in (tmp_path / "test").iterdir()) == ["tiny-maddpg-s0"]
    assert (tmp_path / "test" / "tiny-maddpg-s0" / "metrics.csv").read_bytes() == before


@pytest.mark.slow  # trains or starts processes: the full suite runs it
def test_a_finished_run_whose_spec_differs_only_in_name_counts_as_the_rows(
    local_runs: Path, tmp_path: Path
):
    import shutil

    run = tmp_path / "test" / "tiny-maddpg-s0"
    shutil.copytree(local_runs / "test" / "tiny-maddpg-s0", run)
    spec = run / "spec.yaml"
    spec.write_text(spec.read_text().replace("name: tiny-maddpg", "name: renamed", 1))
    result = CliRunner().invoke(
        app, ["reproduce", str(RECIPE), "--budget", "test", "--out", str(tmp_path), "--dry-run"]
    )
    assert result.exit_code == 0, result.output
    assert "1 finished, 3 to train" in result.output


@pytest.fixture(scope="module")
def one_seed_project(tmp_path_factory) -> Path:
    """A project with reproduce/tiny.yaml (one seed) and its finished reproduction in runs/."""
    import shutil

    project = tmp_path_factory.mktemp("one-seed") / "project"
    (project / "reproduce").mkdir(parents=True)
    (project / "training").mkdir()
    recipe = project / "reproduce" / "tiny.yaml"  # found by name: reproduce/<name>.yaml
    recipe.write_text(
        (HERE / "tiny-recipe.yaml").read_text().replace("seeds: [0, 1]", "seeds: [0]")
    )
    shutil.copy(HERE / "tiny-maddpg.yaml", project / "reproduce" / "tiny-maddpg.yaml")
    shutil.copy(HERE.parent / "training" / "tiny-ds.yaml", project / "training" / "tiny-ds.yaml")
    assert not reproduce(str(recipe), budget="test", jobs=1, out=project / "runs").failed
    return project


@pytest.mark.slow  # trains or starts processes: the full suite runs it
def test_a_reproduction_moved_away_from_its_recipe_finds_it_by_name(
    one_seed_project: Path, tmp_path: Path, monkeypatch
):
    """runs.json's relative recipe path breaks when only the runs move; the name still finds it."""
    import shutil

    from dsmarl.experiments.recipe_outputs import report_again

    project = tmp_path / "project"
    shutil.copytree(one_seed_project, project)
    moved = tmp_path / "elsewhere" / "runs"
    shutil.move(project / "runs", moved)
    report = moved / "test" / "tiny"
    before = (report / "report.md").read_text()
    monkeypatch.chdir(project)
    console = Console(file=io.StringIO(), width=200)
    report_again(report, console)
    assert (report / "report.md").read_text() == before
    assert "its recipe is not at" in console.file.getvalue()


@pytest.mark.slow  # trains or starts processes: the full suite runs it
def test_report_again_warns_of_runs_under_a_label_the_recipe_lost(local_runs: Path):
    from dsmarl.experiments.recipe_outputs import report_again

    report = local_runs / "test" / "tiny"
    index = report / "runs.json"
    original = index.read_text()
    saved = json.loads(original)
    saved["runs"]["MADDPG, renamed"] = saved["runs"].pop("MADDPG")
    index.write_text(json.dumps(saved))
    console = Console(file=io.StringIO(), width=300)
    try:
        report_again(report, console)
    finally:
        index.write_text(original)
        report_again(report, Console(file=io.StringIO()))
    assert "has runs for 'MADDPG, renamed'" in console.file.getvalue()


@pytest.mark.slow  # trains or starts processes: the full suite runs it
def test_a_copied_reproduction_reports_again_byte_for_byte(one_seed_project: Path, tmp_path):
    """As a committed reproduction in a fresh clone elsewhere: runs.json's paths are relative."""
    import shutil

    from dsmarl.experiments.recipe_outputs import report_again

    repo = tmp_path / "repo"
    shutil.copytree(one_seed_project, repo)
    clone = tmp_path / "clone"
    shutil.copytree(repo, clone)
    shutil.rmtree(repo)  # nothing may point back at the original
    report = clone / "runs" / "test" / "tiny"
    before = (report / "report.md").read_text()
    report_again(report, Console(file=io.StringIO()))
    assert (report / "report.md").read_text() == before
    assert "### Runs" in before and "Reproduction wall time" in before
    log = json.loads((clone / "runs" / "test" / "reproduce-log.json").read_text())
    assert log[-1]["runs_finished"] == 2 and log[-1]["wall_s"] > 0


@pytest.mark.parametrize(
    "recipe_path",
    mpe_marked(sorted((HERE.parents[1] / "reproduce").glob("*.yaml")), ids=lambda p: p.stem),
)
def test_every_shipped_recipe_loads_and_expands_at_every_budget(recipe_path: Path, tmp_path: Path):
    from dsmarl.experiments.run_requests import expand

    recipe = load_recipe(recipe_path)
    for budget, plan in recipe.budgets.items():
        requests = expand(recipe, recipe_path, budget, tmp_path)
        seeds = recipe.seeds if plan.seeds is None else plan.seeds
        assert len(requests) == len(recipe.rows) * len(seeds)
        assert {r.seed for r in requests} == set(seeds)
        assert len({r.run_dir for r in requests}) == len(requests)  # no two rows share a run


def test_a_budgets_seeds_replace_the_recipes_and_count_extends_them(tmp_path: Path):
    from dsmarl.experiments.run_requests import choose_seeds, expand

    base = load_recipe(RECIPE)
    budgets = {**base.budgets, "long": base.budgets["test"].model_copy(update={"seeds": [4, 7]})}
    recipe = base.model_copy(update={"budgets": budgets})
    assert choose_seeds(recipe, None, "test") == list(base.seeds)
    assert choose_seeds(recipe, None, "long") == [4, 7]
    assert choose_seeds(recipe, 3, "long") == [4, 7, 0]
    assert {r.seed for r in expand(recipe, RECIPE, "long", tmp_path)} == {4, 7}


def test_a_budget_sets_the_evaluation_warmup_and_checkpoint_fields_it_names(tmp_path: Path):
    base = load_recipe(RECIPE)
    plan = base.budgets["test"].model_copy(
        update={
            "evaluation_episodes": 7,
            "periodic_episodes": 3,
            "num_envs": 5,
            "warmup": 11,
            "keep_final_checkpoint": False,
        }
    )
    recipe = base.model_copy(update={"budgets": {"set": plan, "unset": base.budgets["test"]}})
    for request in expand(recipe, RECIPE, "set", tmp_path):
        spec = request.spec
        assert (spec.evaluation.episodes, spec.evaluation.periodic_episodes) == (7, 3)
        assert (spec.env.num_envs, spec.learner.warmup) == (5, 11)
        assert spec.logging.keep_final_checkpoint is False
    unset = expand(recipe, RECIPE, "unset", tmp_path)
    row_spec = load_spec(RECIPE.parent / base.rows[0].spec)
    assert unset[0].spec.evaluation == row_spec.evaluation


@pytest.mark.slow  # trains or starts processes: the full suite runs it
def test_a_recipe_with_precision_steps_reports_the_shields_precision(local_runs: Path):
    from dsmarl.experiments.recipe_outputs import write_outputs

    recipe = load_recipe(RECIPE).model_copy(update={"precision_steps": 2})
    requests = expand(recipe, RECIPE, "test", local_runs)
    report_dir, _ = write_outputs(
        recipe, RECIPE, requests, "test", local_runs, Console(file=io.StringIO())
    )
    report = json.loads((report_dir / "report.json").read_text())
    ds = next(row for row in report["rows"] if row["label"] == "DS-MADDPG")
    plain = next(row for row in report["rows"] if row["label"] == "MADDPG")
    assert {"precision_col", "precision_cross"} <= set(ds["cells"])
    assert not any(c.startswith("precision_") for c in plain["cells"])  # no dynamic shield
    for column in ("precision_col", "precision_cross"):
        assert all(0.0 <= v <= 1.0 for v in ds["cells"][column]["values"])
    cached = sorted(p.name for p in (local_runs / "test" / "precision").iterdir())
    assert cached == ["tiny-ds-s0-k2.json", "tiny-ds-s1-k2.json"]
    assert "### Shield precision" in (report_dir / "report.md").read_text()


def test_a_cached_execution_shield_evaluation_holds_only_for_the_runs_it_was_made_from(tmp_path):
    """A DS run moved away (or trained again in its place) is evaluated again, not read from a
    cache of the run that was there before."""
    import json

    from dsmarl.experiments.derived_evaluations import _cache_holds

    runs = {name: tmp_path / name for name in ("plain-s0", "ds-s0", "ds-absorbing-s0")}
    for name, run in runs.items():
        run.mkdir()
        (run / "manifest.json").write_text(json.dumps({"finished": f"2026-12-01 {name}"}))
    cache = tmp_path / "execution-shield" / "plain-execution-shield-s0.json"
    cache.parent.mkdir()
    made = {"run": "../plain-s0", "shield": {"from": "../ds-absorbing-s0"}}
    cache.write_text(json.dumps(made))  # an older cache: no finishing times
    assert _cache_holds(cache, runs["plain-s0"], runs["ds-absorbing-s0"])
    assert not _cache_holds(cache, runs["plain-s0"], runs["ds-s0"])
    stamped = {**made, "runs_finished": ["2026-12-01 plain-s0", "2026-12-01 ds-absorbing-s0"]}
    cache.write_text(json.dumps(stamped))
    assert _cache_holds(cache, runs["plain-s0"], runs["ds-absorbing-s0"])
    (runs["ds-absorbing-s0"] / "manifest.json").write_text(json.dumps({"finished": "later"}))
    assert not _cache_holds(cache, runs["plain-s0"], runs["ds-absorbing-s0"])
