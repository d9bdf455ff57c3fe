"""A metric or backup that breaks its contract (dsmarl.shield.contract) is refused early, by
name, on a task of the test's own: the keep-out task (3-D force, its own event `zone`) with
plugins that return NaN or the wrong shape. `dsmarl spec validate` and `dsmarl train` exit 2
naming the spec's file, line and field, the plugin and what was expected, and leave no run
directory; a metric that turns NaN only later stops the run at that step, naming it."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from dsmarl.cli import app
from dsmarl.shield.contract import ShieldContractError
from dsmarl.spec import load_spec
from dsmarl.training.trainer import Trainer

pytest.importorskip("pettingzoo")

ROOT = Path(__file__).resolve().parents[2]
KEEPOUT = ROOT / "examples" / "keepout"

PLUGIN = '''
import numpy as np
from dsmarl.spec import register_backup_policy, register_metric

@register_metric("nan_clearance")
def nan_clearance(observations, actions, context):
    return np.full(observations.shape[:2], np.nan)

@register_metric("column_clearance")
def column_clearance(observations, actions, context):
    return np.ones((*observations.shape[:2], 1))

@register_metric("late_nan_clearance")
def late_nan_clearance(observations, actions, context):
    """Finite at rest, NaN once an agent moves: the probe at reset cannot see it."""
    speed = np.abs(observations[..., 0:3]).sum(axis=-1)
    return np.where(speed > 0, np.nan, 1.0)

@register_backup_policy("flat_escape")
def flat_escape(observations, context, settings):
    return np.zeros((*observations.shape[:2], 2))  # 2 numbers for a 3-D force
'''


def _spec(tmp_path: Path, metric: str = "zone_clearance", backup: str = "zone_escape") -> Path:
    (tmp_path / "broken.py").write_text(PLUGIN)
    text = (KEEPOUT / "ds-maddpg-keepout.yaml").read_text()
    text = text.replace("plugins: [keepout.py]", f"plugins: [{KEEPOUT / 'keepout.py'}, broken.py]")
    text = text.replace(
        "factory: keepout.py:KeepOutEnv", f"factory: {KEEPOUT / 'keepout.py'}:KeepOutEnv"
    )
    text = text.replace("metric: zone_clearance", f"metric: {metric}")
    text = text.replace("policy: zone_escape", f"policy: {backup}")
    path = tmp_path / "spec.yaml"
    path.write_text(text)
    return path


def _line_of(path: Path, needle: str) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if needle in line)


@pytest.mark.parametrize(
    ("metric", "backup", "field", "expected"),
    [
        (
            "nan_clearance",
            "zone_escape",
            "shield.categories[0].metric",
            r"metric 'nan_clearance' of category 'zone' returned a non-finite value \(nan at environment 0, agent 0\)",
        ),
        (
            "column_clearance",
            "zone_escape",
            "shield.categories[0].metric",
            r"metric 'column_clearance' of category 'zone' returned shape \(2, 4, 1\); \(B, n\) = \(2, 4\) expected",
        ),
        (
            "zone_clearance",
            "flat_escape",
            "shield.backup.policy",
            r"backup policy 'flat_escape' returned actions of shape \(2, 4, 2\); \(B, n, A\) = \(2, 4, 3\) expected",
        ),
    ],
    ids=["nan metric", "(B, n, 1) metric", "2-D backup for a 3-D force"],
)
def test_validate_and_train_refuse_a_broken_plugin_by_name(
    tmp_path, metric, backup, field, expected
):
    spec = _spec(tmp_path, metric, backup)
    line = _line_of(spec, metric if "metric" in field else backup)
    runner = CliRunner()
    for command in (
        ["spec", "validate", str(spec)],
        ["train", str(spec), "--out", str(tmp_path / "run")],
    ):
        result = runner.invoke(app, command)
        assert result.exit_code == 2, result.output
        text = " ".join(result.output.split())
        assert f"{spec}, line {line}" in text and field in text, text
        assert re.search(expected, text), text
    assert not (tmp_path / "run").exists()


def test_a_metric_that_turns_nan_stops_the_run_at_that_step(tmp_path):
    spec = load_spec(_spec(tmp_path, "late_nan_clearance"))
    trainer = Trainer(spec)
    with pytest.raises(
        ShieldContractError,
        match=r"'late_nan_clearance' of category 'zone' returned a non-finite value \(nan at environment \d+, agent \d+\)",
    ):
        for _ in range(5):
            trainer.step()


def test_the_probe_draws_from_no_stream_of_the_run():
    """Probing builds copies of the task of its own: a trainer's first steps are the same
    whether or not a probe ran before it."""
    from dsmarl.training.shield_probe import probe_spec_shield

    spec = load_spec(KEEPOUT / "ds-maddpg-keepout.yaml")
    first = Trainer(spec)
    first.step()
    probe_spec_shield(spec)
    second = Trainer(spec)
    second.step()
    np.testing.assert_array_equal(first.observations, second.observations)
    for name, data in first.buffer.data.items():
        np.testing.assert_array_equal(
            data[: first.buffer.size], second.buffer.data[name][: second.buffer.size]
        )
