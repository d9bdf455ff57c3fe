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
from optional_packages import needs_mpe2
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


@needs_mpe2
def test_both_routes_refuse_a_discrete_action_space_in_the_same_words(tmp_path):
    """From Python, a Discrete action space failed inside the action map ('Discrete' object has
    no attribute 'low'); both routes now say what a spec's probe says."""
    from mpe2 import simple_spread_v4

    from dsmarl.shield import Category, ShieldedParallelEnv
    from dsmarl.spec.pettingzoo_probe import box_space_problem

    discrete = simple_spread_v4.parallel_env(N=3, continuous_actions=False)
    expected = box_space_problem("agent_0", "action", discrete.action_space("agent_0"))
    assert expected is not None and "Discrete" in expected
    with pytest.raises(ValueError) as python_route:
        ShieldedParallelEnv(
            discrete, categories=[Category("cross", lambda o, a, c: o[..., 0], threshold=0.1)],
            backup=lambda o, c, s: np.zeros((*o.shape[:2], 2)),
        )  # fmt: skip
    assert str(python_route.value) == expected
    text = (ROOT / "specs" / "mpe-spread" / "ds-maddpg.yaml").read_text()
    spec = tmp_path / "discrete.yaml"
    text = text.replace("continuous_actions: true", "continuous_actions: false")
    spec.write_text(text.replace("  kernel: mpe_spread\n", ""))  # mpe2's own environments
    result = CliRunner().invoke(app, ["spec", "validate", str(spec)])
    assert result.exit_code == 2 and expected in " ".join(result.output.split())


def test_a_backup_gets_a_backup_spec_on_both_routes():
    """settings.options holds a Python route's backup_settings, as it holds a spec's
    shield.backup.options."""
    seen = []

    def escape(observations, context, settings):
        seen.append(settings)
        return keepout_module().zone_escape(observations, context, settings)

    from dsmarl.shield import Category, ShieldedParallelEnv
    from dsmarl.spec.shield import BackupSpec

    module = keepout_module()
    env = ShieldedParallelEnv(
        module.KeepOutEnv(n_agents=3, dims=3, max_steps=10, zone_radius=1.3),
        categories=[Category("zone", module.zone_clearance, threshold=5.0)],  # always unsafe
        backup=escape, backup_settings={"push": 2.0},
        observation={"velocity": (0, 3), "position": (3, 6), "zone": (6, 9), "target": (9, 12)},
        constants={"zone_radius": 1.3, "target_radius": 0.4},
        motion={"dt": 0.1, "damping": 0.25, "sensitivity": 3.0, "mass": 1.0, "max_speed": 1.0},
    )  # fmt: skip
    env.reset(seed=0)
    env.step({a: np.zeros(3, np.float32) for a in env.possible_agents})
    assert seen and isinstance(seen[0], BackupSpec) and seen[0].options == {"push": 2.0}


def keepout_module():
    from dsmarl.spec.plugins import import_file

    return import_file(KEEPOUT / "keepout.py")
