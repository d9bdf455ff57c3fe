"""spec_version 1 and 2 (docs/specs.md, "Spec versions"): the same fields, three defaults that
differ, so that a file means what it meant when it was written; a field a version 1 file sets
keeps its value; the resolved form of either reads back the same; and two specs that resolve to
the same numbers are the same experiment whatever their version."""

from __future__ import annotations

import pytest

from dsmarl.spec import dump_spec, load_spec_text

BODY = "name: x\n"


def _shield(version: int, extra: str = ""):
    return load_spec_text(f"spec_version: {version}\n{BODY}{extra}").shield


def test_the_defaults_of_each_version() -> None:
    one, two = _shield(1), _shield(2)
    assert one.stop_target == "absorbing" and two.stop_target == "continue"
    for c1, c2 in zip(one.categories, two.categories, strict=True):
        assert (c1.threshold.minimum, c1.threshold.on_grid) == (0.0, False)
        assert (c2.threshold.minimum, c2.threshold.on_grid) == ("contact", True)


def test_a_field_a_version_1_file_sets_keeps_its_value() -> None:
    shield = _shield(
        1,
        "shield:\n  stop_target: continue\n  categories:\n"
        "    - {name: col, metric: obstacle_clearance, threshold: {initial: 0.8, on_grid: true}}\n",
    )
    assert shield.stop_target == "continue"
    assert shield.categories[0].threshold.on_grid is True
    assert shield.categories[0].threshold.minimum == 0.0  # left out: version 1's default


@pytest.mark.parametrize("version", [1, 2])
def test_the_resolved_spec_reads_back_the_same(version: int) -> None:
    spec = load_spec_text(f"spec_version: {version}\n{BODY}")
    again = load_spec_text(dump_spec(spec))
    assert again == spec and again.spec_version == version


def test_contact_floors_resolve_from_the_metrics() -> None:
    spec = load_spec_text(f"spec_version: 2\n{BODY}")
    assert spec.threshold_floors() == [0.1, 0.2]  # the flocking task's agent radius, twice it
    wide = load_spec_text(f"spec_version: 2\n{BODY}env: {{agent_radius: 0.15}}\n")
    assert wide.threshold_floors() == [0.15, 0.3]


def test_an_initial_threshold_below_contact_is_refused_naming_the_field() -> None:
    from dsmarl.spec import SpecError

    text = (
        f"spec_version: 2\n{BODY}shield:\n  categories:\n"
        "    - {name: cross, metric: agent_clearance, threshold: {initial: 0.15}}\n"
    )
    with pytest.raises(
        SpecError, match=r"shield.categories\[0\].threshold.initial.*contact value \(0.2\)"
    ):
        load_spec_text(text)


def test_plain_specs_of_either_version_are_the_same_experiment() -> None:
    """A plain learner stops nothing and moves no threshold: its committed spec_version 1 runs
    stand for the spec_version 2 spec."""
    plain = "shield: {kind: none}\nschedule: [{mode: none, episodes: 10}]\n"
    one = load_spec_text(f"spec_version: 1\n{BODY}{plain}")
    two = load_spec_text(f"spec_version: 2\n{BODY}{plain}")
    assert one.same_experiment(two)
    ds_one, ds_two = (
        load_spec_text(f"spec_version: 1\n{BODY}"),
        load_spec_text(f"spec_version: 2\n{BODY}"),
    )
    assert not ds_one.same_experiment(ds_two)
