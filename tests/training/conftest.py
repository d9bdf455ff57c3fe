from pathlib import Path

import pytest

from dsmarl.spec import ExperimentSpec, load_spec

HERE = Path(__file__).resolve().parent


@pytest.fixture
def tiny_spec() -> ExperimentSpec:
    return load_spec(HERE / "tiny-ds.yaml")


@pytest.fixture
def change():
    return with_changes


def with_changes(spec: ExperimentSpec, **sections) -> ExperimentSpec:
    """A copy of `spec` with some sections' fields replaced, revalidated."""
    data = spec.model_dump()
    for section, changes in sections.items():
        if isinstance(changes, dict) and isinstance(data.get(section), dict):
            data[section].update(changes)
        else:
            data[section] = changes
    return ExperimentSpec.model_validate(data)
