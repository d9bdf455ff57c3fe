"""`dsmarl spec show` output loads back to an equal spec, for shipped and generated specs."""

import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from optional_packages import mpe_marked
from typer.testing import CliRunner

from dsmarl.cli import app
from dsmarl.spec import ExperimentSpec, dump_spec, load_spec, load_spec_text

SPECS = sorted((Path(__file__).resolve().parents[2] / "specs").rglob("*.yaml"))

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
positive = st.floats(min_value=1e-9, max_value=1e6, allow_nan=False)
unit = st.floats(min_value=0.0, max_value=1.0, allow_nan=False)
names = st.text(st.characters(blacklist_categories=("Cs",)), min_size=1, max_size=12)
run_names = st.from_regex(r"[A-Za-z0-9_][A-Za-z0-9._-]{0,11}", fullmatch=True).filter(
    lambda name: ".." not in name
)  # a spec's name is a file name (design §9)


@st.composite
def bands(draw):
    lower, upper = sorted(draw(st.lists(unit, min_size=2, max_size=2, unique=True)))
    return {"lower": lower, "upper": upper}


@st.composite
def experiment_specs(draw) -> ExperimentSpec:
    kind = draw(st.sampled_from(["dynamic", "sailr", "none"]))
    modes = {
        "dynamic": ["terminate", "intervene", "none"],
        "sailr": ["intervene", "none"],
        "none": ["none"],
    }
    schedule = [
        {
            "mode": mode,
            "episodes": draw(st.integers(1, 10**6)),
            "band": draw(bands()) if mode != "none" else None,
        }
        for mode in draw(st.lists(st.sampled_from(modes[kind]), min_size=1, max_size=3))
    ]
    category_names = draw(st.lists(names, min_size=1, max_size=3, unique=True))
    categories = [
        {
            "name": name,
            "metric": draw(st.sampled_from(["obstacle_clearance", "agent_clearance"])),
            "event": draw(st.sampled_from(["col", "cross"])),
            "threshold": {
                "initial": draw(st.floats(0, 5)),  # within every [minimum, maximum] drawn
                "delta": draw(positive),
                "minimum": draw(st.none() | st.just(-1.0) | st.just(0.0)),
                "maximum": draw(st.none() | st.just(5.0)),
            },
        }
        for name in category_names
    ]
    data = {
        "spec_version": 1,
        "name": draw(run_names),
        "seed": draw(st.integers(0, 2**32)),
        "threads": draw(st.none() | st.integers(1, 64)),
        "env": {
            "num_envs": draw(st.integers(1, 4096)),
            "damping": draw(st.floats(0, 0.99)),
            "reward": {"flock": draw(st.floats(0, 10))},
        },
        "learner": {
            "algorithm": draw(st.sampled_from(["maddpg", "matd3"])),
            "actor_lr": draw(positive),
            "hidden_sizes": draw(st.lists(st.integers(1, 512), min_size=1, max_size=3)),
            "grad_clip": draw(st.none() | positive),
        },
        "shield": {
            "kind": kind,
            "categories": categories,
            "window": draw(st.integers(1, 10**5)),
            "intervene_stores": draw(st.sampled_from(["applied", "proposed", "both"])),
        },
        "schedule": schedule,
    }
    return ExperimentSpec.model_validate(data)


# Strings the spec loader would read as a float, int, bool or null if written plain (it reads
# YAML 1.2 floats such as 1e3 as well as YAML 1.1's scalars). A name must be file-name safe.
NUMBER_LIKE_NAMES = ["1e3", "0E0", "true", "null", "1_000", "1e-3", "0x1F", "yes", "Off", "1.5"]
NUMBER_LIKE_CATEGORIES = ["+1e3", ".inf", "-.INF", ".NaN", "~", "2001-12-14", "1:30", "=", "<<"]


def spec_with_names(name: str, categories: list[str], stores: str = "both") -> ExperimentSpec:
    return ExperimentSpec.model_validate(
        {
            "spec_version": 1,
            "name": name,
            "shield": {
                "intervene_stores": stores,
                "categories": [
                    {
                        "name": c,
                        "metric": "obstacle_clearance",
                        "event": "col",
                        "threshold": {"initial": 0.8},
                    }
                    for c in categories
                ],
            },
        }
    )


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(experiment_specs())
@example(spec_with_names("1e3", ["0E0", "+1e3"]))
@example(spec_with_names("0E0", ["true", "null", "1_000"], stores="proposed"))
@example(spec_with_names("true", NUMBER_LIKE_CATEGORIES))
@example(spec_with_names("null", NUMBER_LIKE_NAMES))
@example(spec_with_names("1_000", ["yes", "1e-3"], stores="applied"))
def test_dump_then_load_gives_an_equal_spec(spec: ExperimentSpec):
    assert load_spec_text(dump_spec(spec)) == spec


@pytest.mark.parametrize("text", NUMBER_LIKE_NAMES + NUMBER_LIKE_CATEGORIES)
def test_a_string_the_loader_would_read_as_another_type_is_written_quoted(text: str):
    from dsmarl.spec.yaml_io import dump_yaml, parse_yaml

    data = {"name": text, "names": [text, {"name": text}]}
    assert parse_yaml(dump_yaml(data))[0] == data


@pytest.mark.parametrize("path", mpe_marked(SPECS, ids=lambda p: p.name))
def test_shipped_specs_validate_and_show_round_trips(path: Path, tmp_path: Path):
    spec = load_spec(path)
    result = CliRunner().invoke(app, ["spec", "show", str(path)])
    assert result.exit_code == 0, result.output
    shown = tmp_path / "shown.yaml"
    shown.write_text(result.output)
    assert load_spec(shown) == spec


def test_the_eight_table_rows_are_shipped():
    shipped = {p.stem for p in SPECS}
    assert {
        "maddpg",
        "sailr-maddpg",
        "ds-maddpg",
        "ds-maddpg-only-phase1",
        "ds-maddpg-only-phase2",
        "matd3",
        "sailr-matd3",
        "ds-matd3",
    } <= shipped


def test_paper_hyperparameters_are_the_defaults(repo_root: Path):
    spec = load_spec(repo_root / "specs" / "flocking" / "ds-maddpg.yaml")
    col, cross = spec.shield.categories
    assert (col.name, col.threshold.initial, cross.name, cross.threshold.initial) == (
        "col",
        0.8,
        "cross",
        0.5,
    )
    assert col.threshold.delta == cross.threshold.delta == 0.05
    assert spec.shield.window == 500
    assert [(p.mode, p.episodes, p.band.lower, p.band.upper) for p in spec.schedule] == [
        ("terminate", 50_000, 0.03, 0.06),
        ("intervene", 50_000, 0.015, 0.03),
    ]


def test_matd3_resolves_its_algorithm_defaults(repo_root: Path):
    matd3 = load_spec(repo_root / "specs" / "flocking" / "matd3.yaml").learner
    maddpg = load_spec(repo_root / "specs" / "flocking" / "maddpg.yaml").learner
    assert (matd3.twin_critics, matd3.policy_delay, matd3.target_noise) == (True, 2, 0.2)
    assert (maddpg.twin_critics, maddpg.policy_delay, maddpg.target_noise) == (False, 1, 0.0)


def _walk_properties(schema: dict, defs: dict, seen: set):
    yield from schema.get("properties", {}).items()
    for ref in json.dumps(schema.get("properties", {})).split('"$ref": "#/$defs/')[1:]:
        key = ref.split('"')[0]
        if key not in seen:
            seen.add(key)
            yield from _walk_properties(defs[key], defs, seen)


def test_schema_is_json_schema_with_a_description_on_every_field():
    jsonschema = pytest.importorskip("jsonschema")
    result = CliRunner().invoke(app, ["spec", "schema"])
    assert result.exit_code == 0
    schema = json.loads(result.output)
    jsonschema.Draft202012Validator.check_schema(schema)
    undocumented = [
        name
        for name, prop in _walk_properties(schema, schema["$defs"], set())
        if not prop.get("description")
    ]
    assert undocumented == []
    # and a shipped spec, resolved, is valid under it
    jsonschema.validate(
        json.loads(ExperimentSpec(spec_version=1, name="x").model_dump_json()), schema
    )


def test_a_renamed_spec_is_the_same_experiment_and_another_eta_is_not():
    """A reused run's name may differ from the row's spec; a setting that changes numbers may not."""
    spec = load_spec(Path(__file__).resolve().parents[2] / "specs/flocking/sailr-maddpg.yaml")
    renamed = spec.model_copy(update={"name": "sailr-maddpg-eta0.03"})
    assert renamed != spec and renamed.same_experiment(spec) and spec.same_experiment(renamed)
    other_eta = spec.model_copy(
        update={
            "shield": spec.shield.model_copy(
                update={"sailr": spec.shield.sailr.model_copy(update={"eta": 0.03})}
            )
        }
    )
    assert not other_eta.same_experiment(spec)
    assert not spec.model_copy(update={"seed": 1}).same_experiment(spec)


def test_sailrs_settings_change_no_number_of_another_method():
    """A resolved spec records shield.sailr for every kind; a DS run made before SAILR's
    default changed is still the same experiment."""
    spec = load_spec(Path(__file__).resolve().parents[2] / "specs/flocking/ds-maddpg.yaml")
    old_eta = spec.model_copy(
        update={
            "shield": spec.shield.model_copy(
                update={"sailr": spec.shield.sailr.model_copy(update={"eta": 0.03})}
            )
        }
    )
    assert old_eta != spec and old_eta.same_experiment(spec)


NUMBER_LIKE_SPEC = """\
spec_version: 1
name: "{name}"
env: {{num_envs: 8, max_steps: 40}}
learner: {{batch_size: 32, buffer_size: 2000, warmup: 128, update_every: 50, hidden_sizes: [8]}}
evaluation: {{episodes: 8}}
shield:
  window: 10
  categories:
    - {{name: "{col}", metric: obstacle_clearance, event: col, threshold: {{initial: 0.8}}}}
    - {{name: "{cross}", metric: agent_clearance, event: cross, threshold: {{initial: 0.5}}}}
schedule:
  - {{mode: terminate, episodes: 20, band: {{lower: 0.03, upper: 0.06}}}}
  - {{mode: intervene, episodes: 20, band: {{lower: 0.015, upper: 0.03}}}}
"""


@pytest.mark.parametrize(
    ("name", "col", "cross"), [("1e3", "+1e3", "0E0"), ("null", "true", "1_000")]
)
def test_number_like_names_survive_spec_show_and_a_run_directory(
    name: str, col: str, cross: str, tmp_path: Path
):
    """A run writes its resolved spec to spec.yaml; eval and resume read it back."""
    spec_file = tmp_path / "spec.yaml"
    spec_file.write_text(NUMBER_LIKE_SPEC.format(name=name, col=col, cross=cross))
    spec = load_spec(spec_file)
    assert (spec.name, [c.name for c in spec.shield.categories]) == (name, [col, cross])
    runner = CliRunner()
    shown = runner.invoke(app, ["spec", "show", str(spec_file)])
    assert shown.exit_code == 0, shown.output
    assert load_spec_text(shown.output) == spec

    run = tmp_path / "run"
    train = ["train", str(spec_file), "--out", str(run), "--threads", "1", "--quiet"]
    trained = runner.invoke(app, train)
    assert trained.exit_code == 0, trained.output
    assert load_spec(run / "spec.yaml") == spec
    evaluated = runner.invoke(app, ["eval", str(run), "--episodes", "4", "--json"])
    assert evaluated.exit_code == 0, evaluated.output
    assert set(json.loads(evaluated.output)["shield"]["thresholds"]) == {col, cross}
    resumed = runner.invoke(app, [*train, "--resume"])  # finished: reads spec.yaml, trains no more
    assert resumed.exit_code == 0, resumed.output
