"""The registries refuse a taken name, except for the same function of the same file imported a
second time (as a plugin and by `import`, say)."""

from __future__ import annotations

import importlib.util

import pytest

from dsmarl.core.registry import Registry

PLUGIN = """
from dsmarl.core.registry import metrics

@metrics.register("test_registry_twice")
def twice(observations, actions, context):
    return observations[..., 0]
"""


def _import_as(name: str, path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_taken_name_needs_replace_and_a_builtin_name_too():
    registry = Registry("safety metric", builtin=("built_in",))

    def first(observations, actions, context):
        return observations

    def second(observations, actions, context):
        return actions

    registry.register("mine")(first)
    with pytest.raises(ValueError, match="'mine' is already registered"):
        registry.register("mine")(second)
    with pytest.raises(ValueError, match="'built_in' is a built-in"):
        registry.register("built_in")(second)
    replacement = registry.register("mine", replace=True)(second)
    assert registry.get("mine") is replacement


def test_the_same_file_imported_under_two_names_registers_once(tmp_path):
    from dsmarl.core.registry import metrics

    path = tmp_path / "plugin.py"
    path.write_text(PLUGIN)
    _import_as("test_registry_first", path)
    second = _import_as("test_registry_second", path)
    assert metrics.get("test_registry_twice") is second.twice
    other = tmp_path / "other.py"
    other.write_text(PLUGIN)  # the same code in another file is another function
    with pytest.raises(ValueError, match="already registered"):
        _import_as("test_registry_other", other)


def test_a_refused_registration_leaves_the_metric_s_contact_value():
    from dsmarl.core.registry import MetricRegistry

    registry = MetricRegistry("safety metric", builtin=("clearance",))
    registry.register_builtin("clearance", contact=0.1)(lambda o, a, c: o)
    with pytest.raises(ValueError, match="built-in"):
        registry.register("clearance")(lambda o, a, c: o)  # no replace=True: refused
    assert registry.contact("clearance", None) == 0.1
    registry.register("clearance", replace=True, contact=0.3)(lambda o, a, c: o)
    assert registry.contact("clearance", None) == 0.3
