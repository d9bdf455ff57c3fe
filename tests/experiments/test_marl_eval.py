"""A report's runs in marl-eval's JSON layout, and rliable's aggregates from it (the field's
tools, design §11): the layout of marl-eval's README, the numbers of the runs' eval.json."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from dsmarl.cli import app
from dsmarl.experiments.marl_eval import FILE

ROOT = Path(__file__).resolve().parents[2]
TABLE1 = ROOT / "docs" / "results" / "paper" / "table1"


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> Path:
    """dsmarl report on a copy of the committed Table I reproduction writes marl_eval.json."""
    import shutil

    root = tmp_path_factory.mktemp("marl-eval") / "paper"
    skip = shutil.ignore_patterns("*.pt", "*.png", "*.pdf")  # the report reads none of them
    shutil.copytree(ROOT / "docs" / "results" / "paper", root, ignore=skip)
    result = CliRunner().invoke(app, ["report", str(root / "table1")])
    assert result.exit_code == 0, result.output
    return root / "table1"


def test_the_file_has_marl_eval_s_layout(written: Path):
    data = json.loads((written / FILE).read_text())
    assert list(data) == ["dsmarl"] and list(data["dsmarl"]) == ["flocking_navigation"]
    algorithms = data["dsmarl"]["flocking_navigation"]
    runs = json.loads((written / "runs.json").read_text())["runs"]
    for algorithm, seeds in algorithms.items():
        assert set(seeds) <= {f"seed_{s}" for s in range(10)}
        for name, run in seeds.items():
            steps = [key for key in run if key.startswith("step_")]
            assert steps == [f"step_{k}" for k in range(len(steps))]
            counts = [run[key]["step_count"] for key in steps]
            assert counts == sorted(counts) and all(isinstance(c, int) for c in counts)
            for key in [*steps, "absolute_metrics"]:
                for metric, values in run[key].items():
                    if metric != "step_count":
                        assert isinstance(values, list) and all(
                            isinstance(v, float) for v in values
                        )
            evaluation = json.loads(
                (written / _run_path(runs, algorithm, name) / "eval.json").read_text()
            )
            final = run["absolute_metrics"]
            assert final["success_rate"] == [evaluation["shielded"]["success_rate"]]
            assert final["total_unsafety_rate"] == [evaluation["training"]["total_unsafety_rate"]]


def _run_path(runs: dict, algorithm: str, name: str) -> str:
    seed = name.removeprefix("seed_")
    [path] = [p for p in runs[algorithm] if p.endswith(f"-s{seed}")]
    return path


def test_rliable_s_aggregates_from_the_file_equal_those_from_eval_json(written: Path):
    pytest.importorskip("rliable")
    from dsmarl.experiments.aggregate_plot import rliable_aggregates, score_matrices

    runs = json.loads((written / "runs.json").read_text())["runs"]
    from_eval = {}
    for algorithm, paths in runs.items():
        values = [
            json.loads((written / p / "eval.json").read_text())["shielded"]["success_rate"]
            for p in paths
            if (written / p / "eval.json").exists()
        ]
        if values:
            from_eval[algorithm] = np.array(values).reshape(-1, 1)
    from_file = score_matrices(json.loads((written / FILE).read_text()), "success_rate")
    assert list(from_file) == list(from_eval)
    expected = rliable_aggregates(from_eval, "success_rate", reps=300)
    assert rliable_aggregates(from_file, "success_rate", reps=300) == expected
    iqm = expected["iqm"]["MADDPG"]
    values = np.sort(from_eval["MADDPG"].ravel())
    assert iqm == pytest.approx(np.mean(values[1:4]))  # IQM of 5 seeds: the middle three
    assert expected["iqm_interval"]["MADDPG"][0] <= iqm <= expected["iqm_interval"]["MADDPG"][1]


def test_the_aggregate_view_is_drawn(written: Path, tmp_path: Path):
    pytest.importorskip("rliable")
    from dsmarl.experiments.aggregate_plot import plot_aggregates

    [png, pdf] = plot_aggregates(written, "unsafety_rate", tmp_path, reps=200)
    assert png.name == "table1-unsafety_rate-rliable.png" and png.stat().st_size > 10_000
    assert pdf.exists()
    missing = CliRunner().invoke(
        app, ["plot", "--aggregate", str(tmp_path), "--out", str(tmp_path)]
    )
    assert missing.exit_code == 2 and "marl_eval.json" in missing.output
