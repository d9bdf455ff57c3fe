"""One naming rule for run directories (NAME-sSEED, from the spec's name), and paths that stay
inside --out: `dsmarl train` and `dsmarl reproduce` agree, a recipe cannot name a path outside."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from optional_packages import needs_mpe2

from dsmarl.experiments.recipe import load_recipe
from dsmarl.experiments.run_requests import expand
from dsmarl.spec import SpecError, load_spec
from dsmarl.training.run_dir import RunDir, run_dir_name

ROOT = Path(__file__).resolve().parents[2]
EXPERIMENTS = ROOT / "tests" / "experiments"
TINY = Path(__file__).resolve().parent / "tiny-ds.yaml"


def _recipe(tmp_path: Path, text: str) -> Path:
    """tests/experiments/tiny-recipe.yaml, its specs copied beside it, edited by `text`."""
    shutil.copy(EXPERIMENTS / "tiny-maddpg.yaml", tmp_path / "tiny-maddpg.yaml")
    shutil.copy(TINY, tmp_path / "other-file-name.yaml")
    recipe = (EXPERIMENTS / "tiny-recipe.yaml").read_text()
    recipe = recipe.replace("../training/tiny-ds.yaml", "other-file-name.yaml")
    path = tmp_path / "recipe.yaml"
    path.write_text(text(recipe) if callable(text) else recipe)
    return path


def test_reproduce_names_a_run_as_train_does_by_the_specs_name_not_its_file(tmp_path: Path):
    path = _recipe(tmp_path, lambda text: text)
    requests = expand(load_recipe(path), path, "test", tmp_path / "out")
    ds = [r for r in requests if r.label == "DS-MADDPG"]
    assert [r.run_dir.name for r in ds] == ["tiny-ds-s0", "tiny-ds-s1"]  # not other-file-name-s0
    assert all(r.run_dir.name == run_dir_name(r.spec) for r in requests)
    assert all(r.run_dir.parent == tmp_path / "out" / "test" for r in requests)


def test_two_rows_of_different_experiments_under_one_name_are_refused(tmp_path: Path):
    (tmp_path / "twin.yaml").write_text(
        TINY.read_text().replace("batch_size: 64", "batch_size: 32")
    )  # the same name, tiny-ds, and another experiment
    path = _recipe(tmp_path, lambda text: text.replace("tiny-maddpg.yaml", "twin.yaml"))
    with pytest.raises(ValueError, match=r"rows 'MADDPG' and 'DS-MADDPG' name different"):
        expand(load_recipe(path), path, "test", tmp_path / "out")


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("name: tiny\n", "name: ../../escaped\n", "name"),
        ("{name: figtiny,", "{name: ../figtiny,", "figures[0].name"),
    ],
)
def test_a_recipe_naming_a_path_outside_out_is_refused(tmp_path: Path, old, new, field):
    path = _recipe(tmp_path, lambda text: text.replace(old, new))
    with pytest.raises(SpecError) as error:
        expand(load_recipe(path), path, "test", tmp_path / "out")
    assert [issue.field for issue in error.value.issues] == [field]
    assert "names a file or directory" in str(error.value)


def test_a_budget_naming_a_path_outside_out_is_refused(tmp_path: Path):
    path = _recipe(tmp_path, lambda text: text.replace("  test: {", "  ../up: {"))
    with pytest.raises(SpecError, match=r"field budgets: '\.\./up' names a file or directory"):
        expand(load_recipe(path), path, "../up", tmp_path / "out")


@needs_mpe2  # the mpe-spread recipe's runs are among them
def test_the_committed_run_directories_keep_their_names_under_the_rule():
    """Every run directory committed under docs/results/BUDGET is a run some recipe asks for at
    that budget: a change of the naming rule would leave them behind, and the reports with them."""
    results = ROOT / "docs" / "results"
    requested: dict[str, set[Path]] = {}
    for recipe_path in sorted((ROOT / "reproduce").glob("*.yaml")):
        recipe = load_recipe(recipe_path)
        for budget in recipe.budgets:
            runs = {r.run_dir for r in expand(recipe, recipe_path, budget, results)}
            requested.setdefault(budget, set()).update(runs)
    # paper-single/ holds runs of `dsmarl train`, which no recipe names
    committed = [
        path.parent
        for path in sorted(results.glob("*/*/manifest.json"))
        if path.parent.parent.name in requested
    ]
    assert {run.parent.name for run in committed} >= {"paper", "quick"}
    for run in committed:
        assert run in requested[run.parent.name], run


def test_small_files_from_another_machine_stay_inside_the_run(tmp_path: Path):
    run = RunDir(tmp_path / "run")
    for name in ("../outside.json", "plugins/../../x.py", "/etc/x", "plugins/sub/x.py"):
        with pytest.raises(ValueError, match="not one of a run directory's small files"):
            run.write_small_files({name: b"x"})
    run.write_small_files({"eval.json": b"{}", "plugins/far.py": b"# far\n"})
    assert run.small_files() == {"eval.json": b"{}", "plugins/far.py": b"# far\n"}


def test_train_names_its_default_directory_by_the_rule():
    spec = load_spec(TINY).model_copy(update={"seed": 3})
    assert run_dir_name(spec) == "tiny-ds-s3"
