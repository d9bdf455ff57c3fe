"""Every kind of bad spec a person writes gets exit code 2 and one clear message, no traceback."""

from pathlib import Path

import pytest
from typer.testing import CliRunner

from dsmarl.cli import app
from dsmarl.spec import SpecError, load_spec

HEADER = "spec_version: 1\nname: bad\n"

# (case, file text or None for a missing file, expected line, expected field, words in message)
BAD_SPECS = [
    (
        "unknown key",
        HEADER + "learner:\n  actor_lrr: 1e-3\n",
        4,
        "learner.actor_lrr",
        "did you mean 'actor_lr'",
    ),
    (
        "wrong type",
        HEADER + "learner:\n  batch_size: lots\n",
        4,
        "learner.batch_size",
        "valid integer",
    ),
    ("missing spec_version", "name: x\n", 1, "spec_version", "missing spec_version"),
    (
        "unknown version",
        "spec_version: 3\nname: x\n",
        1,
        "spec_version",
        "reads spec_version 1 and 2",
    ),
    (
        "lower >= upper",
        HEADER
        + "schedule:\n  - mode: terminate\n    episodes: 10\n    band: {lower: 0.06, upper: 0.03}\n",
        6,
        "schedule[0].band",
        "must be < upper",
    ),
    (
        "negative delta",
        HEADER + "shield:\n  categories:\n    - name: col\n      metric: obstacle_clearance\n"
        "      threshold:\n        initial: 0.8\n        delta: -0.05\n",
        9,
        "shield.categories[0].threshold.delta",
        "greater than 0",
    ),
    (
        "window 0",
        HEADER + "shield:\n  window: 0\n",
        4,
        "shield.window",
        "greater than or equal to 1",
    ),
    ("duplicate key", HEADER + "seed: 1\nseed: 2\n", 4, "seed", "duplicate key 'seed'"),
    (
        "duplicate category",
        HEADER + "shield:\n  categories:\n"
        "    - {name: col, metric: obstacle_clearance, threshold: {initial: 0.8}}\n"
        "    - {name: col, metric: agent_clearance, threshold: {initial: 0.5}}\n",
        6,
        "shield.categories[1].name",
        "used twice",
    ),
    (
        "unknown metric",
        HEADER + "shield:\n  categories:\n"
        "    - {name: col, metric: obstacle_clearence, threshold: {initial: 0.8}}\n",
        5,
        "shield.categories[0].metric",
        "unknown safety metric 'obstacle_clearence'",
    ),
    ("empty schedule", HEADER + "schedule: []\n", 3, "schedule", "at least 1"),
    ("not YAML", HEADER + "learner: {gamma: [0.9\n", 4, "", "not valid YAML"),
    ("empty file", "", 1, "", "file is empty"),
    ("no such file", None, None, "", "file not found"),
    ("top level a list", "- 1\n- 2\n", 1, "", "expected a YAML mapping"),
    (
        "none shield with intervene phase",
        HEADER + "shield: {kind: none}\nschedule:\n  - {mode: intervene, episodes: 5}\n",
        5,
        "schedule[0].mode",
        "shield.kind is 'none'",
    ),
    (
        "dynamic phase without band",
        HEADER + "schedule:\n  - {mode: terminate, episodes: 5}\n",
        4,
        "schedule[0]",
        "needs a band",
    ),
    (
        "phase episodes 0",
        HEADER + "schedule:\n  - {mode: none, episodes: 0}\n",
        4,
        "schedule[0].episodes",
        "greater than or equal to 1",
    ),
    (
        "band outside [0, 1]",
        HEADER + "schedule:\n  - {mode: terminate, episodes: 5, band: {lower: 0.1, upper: 1.5}}\n",
        4,
        "schedule[0].band.upper",
        "less than or equal to 1",
    ),
    (
        "unknown backup policy",
        HEADER + "shield:\n  backup: {policy: magic}\n",
        4,
        "shield.backup.policy",
        "unknown backup policy",
    ),
    (
        "bad literal",
        HEADER + "learner: {algorithm: mappo}\n",
        3,
        "learner.algorithm",
        "'maddpg' or 'matd3'",
    ),
]


@pytest.mark.parametrize(
    ("case", "text", "line", "field", "words"), BAD_SPECS, ids=[c[0] for c in BAD_SPECS]
)
def test_bad_spec_is_reported_with_file_line_and_field(
    tmp_path: Path, case, text, line, field, words
):
    path = tmp_path / "bad.yaml"
    if text is not None:
        path.write_text(text)
    with pytest.raises(SpecError) as caught:
        load_spec(path)
    message = str(caught.value)
    assert str(path) in message
    assert words in message
    if line is not None:
        assert f"line {line}," in message
    if field:
        assert f"field {field}:" in message

    result = CliRunner().invoke(app, ["spec", "validate", str(path)])
    assert result.exit_code == 2
    assert result.exception is None or isinstance(result.exception, SystemExit)
    assert "Traceback" not in result.output
    assert words in " ".join(result.output.split())


def test_all_errors_of_a_file_are_reported_together(tmp_path: Path):
    path = tmp_path / "two.yaml"
    path.write_text(HEADER + "seed: -1\nlearner: {gamma: 2}\n")
    with pytest.raises(SpecError) as caught:
        load_spec(path)
    fields = [issue.field for issue in caught.value.issues]
    assert fields == ["seed", "learner.gamma"]


def test_yaml_1_2_floats_are_numbers_not_strings(tmp_path: Path):
    path = tmp_path / "floats.yaml"
    path.write_text(HEADER + "learner: {actor_lr: 1e-3, critic_lr: 2E-4}\n")
    spec = load_spec(path)
    assert spec.learner.actor_lr == 1e-3
    assert spec.learner.critic_lr == 2e-4


def test_validate_reports_each_file_and_fails_if_any_is_bad(tmp_path: Path, repo_root: Path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\n")
    good = repo_root / "specs" / "flocking" / "maddpg.yaml"
    result = CliRunner().invoke(app, ["spec", "validate", str(good), str(bad)])
    assert result.exit_code == 2
    assert "ok" in result.output


def test_a_plugin_module_registers_a_metric_the_spec_can_name(tmp_path: Path):
    (tmp_path / "my_metrics.py").write_text(
        "from dsmarl.spec import register_metric\n\n"
        "@register_metric('speed_margin_test')\n"
        "def speed_margin(observations, actions, context):\n"
        "    return observations[..., 0] * 0\n"
    )
    path = tmp_path / "custom.yaml"
    path.write_text(
        HEADER + "plugins: [my_metrics.py]\nshield:\n  categories:\n"
        "    - {name: fast, metric: speed_margin_test, event: col, threshold: {initial: 0.1}}\n"
    )
    spec = load_spec(path)
    assert spec.shield.categories[0].metric == "speed_margin_test"
    assert spec.shield.categories[0].event == "col"


def test_a_plugin_that_cannot_be_imported_is_a_spec_error(tmp_path: Path):
    path = tmp_path / "custom.yaml"
    path.write_text(HEADER + "plugins: [no_such_module_xyz]\n")
    with pytest.raises(SpecError, match=r"line 3, .*plugins\[0\].*cannot import plugin"):
        load_spec(path)
