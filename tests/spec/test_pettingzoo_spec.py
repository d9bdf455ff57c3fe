"""`env: {kind: pettingzoo}` (design §15): the MPE specs load and round-trip, flocking specs load
as they always did, and what a PettingZoo task cannot be is refused naming file, line and field."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from dsmarl.cli import app
from dsmarl.spec import EnvSpec, ExperimentSpec, SpecError, dump_spec, load_spec, load_spec_text
from dsmarl.spec.pettingzoo_env import PettingZooEnvSpec

ROOT = Path(__file__).resolve().parents[2]
MPE_SPECS = sorted((ROOT / "specs" / "mpe-spread").glob("*.yaml"))
POINTS = Path(__file__).with_name("pettingzoo_envs.py")

pytest.importorskip("mpe2")

POINT_TASK = """\
spec_version: 1
name: points
env:
  kind: pettingzoo
  factory: {factory}
  kwargs: {kwargs}
  observation: {{position: [0, 2], velocity: [2, 4]}}
  action_map: {action_map}
  motion: {{dt: 0.1, damping: 0.5, sensitivity: 1.0, mass: 1.0}}
  outcomes: {{events: {{cross: touch}}, success: home}}
shield:
  kind: none
  categories:
    - {{name: cross, metric: agent_clearance, threshold: {{initial: 0.2}}}}
schedule:
  - {{mode: none, episodes: 10}}
"""


def point_spec(tmp_path: Path, *, kwargs: str = "{}", action_map: str = "force") -> Path:
    """A spec of the PointMasses task next to a copy of its factory's file."""
    shutil.copy(POINTS, tmp_path / "points_env.py")
    text = POINT_TASK.format(factory="points_env.py:make", kwargs=kwargs, action_map=action_map)
    path = tmp_path / "points.yaml"
    path.write_text(text)
    return path


def error_of(path: Path) -> SpecError:
    with pytest.raises(SpecError) as caught:
        load_spec(path)
    return caught.value


# ---------------------------------------------------------------------- what loads


@pytest.mark.parametrize("path", MPE_SPECS, ids=lambda p: p.stem)
def test_the_mpe_specs_load_and_round_trip(path: Path):
    spec = load_spec(path)
    assert isinstance(spec.env, PettingZooEnvSpec)
    assert (spec.env.n_agents, spec.env.obs_dim, spec.env.events) == (3, 18, ("cross",))
    assert spec.env.task.action_shape == (5,) and spec.env.task.probe_steps == 25
    assert [c.event for c in spec.shield.categories] == ["cross"]
    assert load_spec_text(dump_spec(spec)) == spec


def test_dsmarl_spec_validate_passes_the_mpe_specs():
    result = CliRunner().invoke(app, ["spec", "validate", *map(str, MPE_SPECS)])
    assert result.exit_code == 0, result.output
    assert result.output.count("ok ") == len(MPE_SPECS) == 10


def test_flocking_specs_load_as_before():
    assert isinstance(ExperimentSpec(spec_version=1, name="x").env, EnvSpec)
    plain = load_spec_text("spec_version: 1\nname: x\nenv: {num_envs: 4}\n")
    named = load_spec_text("spec_version: 1\nname: x\nenv: {kind: flocking, num_envs: 4}\n")
    assert plain == named and isinstance(plain.env, EnvSpec) and plain.env.kind == "flocking"
    # the resolved flocking spec is what it always was: no kind written
    assert dump_spec(named) == dump_spec(plain) and "kind" not in plain.model_dump()["env"]
    for path in sorted((ROOT / "specs" / "flocking").glob("*.yaml")):
        spec = load_spec(path)
        assert isinstance(spec.env, EnvSpec) and "kind" not in spec.model_dump()["env"]


def test_a_file_factory_resolves_next_to_the_spec(tmp_path: Path, monkeypatch):
    path = point_spec(tmp_path)
    monkeypatch.chdir(ROOT)  # not the spec's directory
    spec = load_spec(path)
    assert spec.env.factory == f"{(tmp_path / 'points_env.py').resolve()}:make"  # absolute
    assert spec.env.task.agents == ("agent_0", "agent_1")
    assert load_spec_text(dump_spec(spec)) == spec  # from any working directory
    assert spec.env.layout().slices["velocity"] == slice(2, 4)


def test_info_keys_give_events_and_success(tmp_path: Path):
    spec = load_spec(point_spec(tmp_path))
    infos = [
        {"agent_0": {"touch": True, "home": True}, "agent_1": {"touch": True, "home": True}},
        {"agent_0": {"touch": False, "home": True}, "agent_1": {"home": False}},
    ]
    outcomes = spec.env.step_outcomes(np.zeros((2, 2, 4)), np.zeros((2, 2, 4)), infos)
    np.testing.assert_array_equal(outcomes.events["cross"], [[True, True], [False, False]])
    np.testing.assert_array_equal(outcomes.success, [True, False])


# ---------------------------------------------------------------------- what is refused

MPE_ENV = """\
spec_version: 1
name: bad
plugins: [dsmarl.envs.mpe.spread]
env:
  kind: pettingzoo
  factory: mpe2.simple_spread_v4:parallel_env
  kwargs: {N: 3, continuous_actions: true}
  observation: {velocity: [0, 2], landmarks: [4, 10], others: [10, 14]}
  constants: {agent_size: 0.15, success_radius: 0.1}
  action_map: mpe_continuous
  motion: {dt: 0.1, damping: 0.25, sensitivity: 5.0, mass: 1.0}
  outcomes: {function: mpe_spread}
shield:
  categories:
    - {name: cross, metric: mpe_agent_clearance, threshold: {initial: 0.5}}
  backup: {policy: mpe_repulsive_field}
"""

# (case, text replaced, its replacement, line, field, words in the message)
BAD_MPE = [
    (
        "discrete actions",
        "continuous_actions: true",
        "continuous_actions: false",
        6,
        "env.factory",
        "is Discrete(5); a PettingZoo task needs 1-D Box action spaces",
    ),
    ("unknown kind", "kind: pettingzoo", "kind: gym", 5, "env.kind", "'flocking' (the default)"),
    ("typo", "  factory:", "  facotry:", 6, "env.facotry", "did you mean 'factory'"),
    ("no module", "mpe2.simple_spread_v4", "mpe3.spread", 6, "env.factory", "cannot import"),
    ("bad kwargs", "N: 3,", "M: 3,", 7, "env.kwargs", "TypeError"),
    (
        "slice too long",
        "others: [10, 14]",
        "others: [10, 16]",
        8,
        "env.observation.others",
        "must hold 4 entries with 3 agents",
    ),
    (
        "slice beyond",
        "landmarks: [4, 10]",
        "landmarks: [4, 30]",
        8,
        "env.observation.landmarks",
        "within the observation [0, 18)",
    ),
    (
        "action map",
        "action_map: mpe_continuous",
        "action_map: force",
        10,
        "env.action_map",
        "actions in [-1.0, 1.0]",
    ),
    (
        "outcomes",
        "function: mpe_spread",
        "function: mpe_tag",
        12,
        "env.outcomes.function",
        "unknown outcome function",
    ),
    (
        "event",
        "{name: cross, metric",
        "{name: col, metric",
        15,
        "shield.categories[0].event",
        "does not report; it reports cross",
    ),
    (
        "flocking metric",
        "metric: mpe_agent_clearance",
        "metric: obstacle_clearance",
        15,
        "shield.categories[0].metric",
        "rangefinders",
    ),
    (
        "flocking backup",
        "policy: mpe_repulsive_field",
        "policy: repulsive_field",
        16,
        "shield.backup.policy",
        "e.g. mpe_repulsive_field",
    ),
    (
        "stores the proposal",
        "  backup: {policy: mpe_repulsive_field}\n",
        "  backup: {policy: mpe_repulsive_field}\n  intervene_stores: proposed\n",
        13,
        "shield.proposal_penalty",
        "this task has no crash penalty to default to; set proposal_penalty",
    ),
    (
        "a penalty nothing pays",
        "  backup: {policy: mpe_repulsive_field}\n",
        "  backup: {policy: mpe_repulsive_field}\n  proposal_penalty: 5.0\n",
        17,
        "shield.proposal_penalty",
        "which this spec never stores",
    ),
]


@pytest.mark.parametrize(("case", "old", "new", "line", "field", "words"), BAD_MPE)
def test_a_bad_pettingzoo_task_is_refused_naming_the_field(
    tmp_path, case, old, new, line, field, words
):
    assert old in MPE_ENV, case
    path = tmp_path / "bad.yaml"
    path.write_text(MPE_ENV.replace(old, new, 1))
    message = str(error_of(path))
    assert f"{path}, line {line}" in message, message
    assert f"field {field}:" in message, message
    assert words in message, message


def test_an_agent_that_leaves_mid_episode_is_refused(tmp_path: Path):
    message = str(error_of(point_spec(tmp_path, kwargs="{steps: 6, leave_at: 3}")))
    assert "field env.factory:" in message and "line 5" in message
    assert "agent_1 left the episode at step 3 while agent_0 went on" in message
    assert "every agent alive for the whole episode" in message


def test_an_aec_environment_is_refused(tmp_path: Path):
    path = point_spec(tmp_path)
    path.write_text(path.read_text().replace("points_env.py:make", "points_env.py:make_aec"))
    assert "not a PettingZoo ParallelEnv" in str(error_of(path))


def test_the_cli_exits_2_on_a_bad_task(tmp_path: Path):
    path = point_spec(tmp_path, kwargs="{discrete: true}")
    result = CliRunner().invoke(app, ["spec", "validate", str(path)])
    assert result.exit_code == 2
    assert "field env.factory" in result.output and "Box" in result.output
