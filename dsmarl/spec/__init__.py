"""The typed experiment spec: pydantic models, YAML load / dump, JSON Schema.

spec = load_spec("specs/flocking/ds-maddpg.yaml")   # raises SpecError on bad input
print(dump_spec(spec))                              # every default filled in
"""

from __future__ import annotations

import json
from pathlib import Path

from dsmarl.core.registry import (
    backup_policies,
    metrics,
    register_action_map,
    register_backup_policy,
    register_measures,
    register_metric,
    register_outcomes,
)
from dsmarl.spec.action_maps import ActionMap
from dsmarl.spec.env import EnvSpec, RewardSpec
from dsmarl.spec.errors import SpecError, SpecIssue
from dsmarl.spec.experiment import (
    SPEC_VERSION,
    SPEC_VERSIONS,
    BandSpec,
    EvaluationSpec,
    ExperimentSpec,
    LoggingSpec,
    PhaseSpec,
)
from dsmarl.spec.learner import LearnerSpec, NoiseSpec
from dsmarl.spec.pettingzoo_env import StepOutcomes, spec_directory
from dsmarl.spec.plugins import import_plugins, refuse_untrusted_factory, resolve_plugin_files
from dsmarl.spec.shield import BackupSpec, CategorySpec, SailrSpec, ShieldSpec, ThresholdSpec
from dsmarl.spec.yaml_io import (
    dump_yaml,
    error_at,
    parse_yaml,
    read_yaml,
    validate_data,
)

__all__ = [
    "SPEC_VERSION",
    "SPEC_VERSIONS",
    "ActionMap",
    "BackupSpec",
    "BandSpec",
    "CategorySpec",
    "EnvSpec",
    "EvaluationSpec",
    "ExperimentSpec",
    "LearnerSpec",
    "LoggingSpec",
    "NoiseSpec",
    "PhaseSpec",
    "RewardSpec",
    "SailrSpec",
    "ShieldSpec",
    "SpecError",
    "SpecIssue",
    "StepOutcomes",
    "ThresholdSpec",
    "backup_policies",
    "dump_spec",
    "load_spec",
    "load_spec_text",
    "metrics",
    "register_action_map",
    "register_backup_policy",
    "register_measures",
    "register_metric",
    "register_outcomes",
    "spec_schema",
]


def load_spec(path: str | Path, *, trusted: bool = True) -> ExperimentSpec:
    """Read, check and resolve a spec file; raise SpecError naming file, line and field.

    Plugin files are found relative to the file and kept as absolute paths. trusted=False
    (a run directory's spec) imports no plugin whose code has not run here (spec/plugins.py).
    """
    data, marks = read_yaml(path)
    return _build(data, marks, str(path), Path(path).resolve().parent, trusted)


def load_spec_text(
    text: str, source: str = "<string>", base_dir: str | Path | None = None
) -> ExperimentSpec:
    """As `load_spec`, from a YAML string (plugin files relative to `base_dir`, default the
    working directory)."""
    data, marks = parse_yaml(text, source)
    return _build(data, marks, source, Path(base_dir or Path.cwd()).resolve(), True)


def _build(data: dict, marks: dict, source: str, base_dir: Path, trusted: bool) -> ExperimentSpec:
    if "spec_version" not in data:
        missing = f"missing spec_version; start the file with 'spec_version: {SPEC_VERSION}'"
        raise SpecError(source, [SpecIssue(1, 1, "spec_version", missing)])
    version = data["spec_version"]
    if version not in SPEC_VERSIONS or isinstance(version, bool):
        from dsmarl import __version__

        raise error_at(
            source,
            marks,
            ("spec_version",),
            f"spec_version {version!r} cannot be read by dsmarl {__version__}, "
            f"which reads spec_version {' and '.join(map(str, SPEC_VERSIONS))}",
        )
    if "plugins" in data:
        data = {**data, "plugins": resolve_plugin_files(data["plugins"], base_dir)}
    import_plugins(data.get("plugins", []), source, marks, trusted=trusted)
    if not trusted:
        refuse_untrusted_factory(data.get("env"), source, marks, base_dir)
    with spec_directory(base_dir):  # an env factory file resolves next to the spec, as plugins do
        return validate_data(data, marks, ExperimentSpec, source)


def dump_spec(spec: ExperimentSpec) -> str:
    """The fully resolved spec as YAML; `load_spec_text(dump_spec(s)) == s`."""
    return dump_yaml(spec.model_dump(mode="json"))


def spec_schema() -> str:
    """JSON Schema of the spec, with every field's description."""
    return json.dumps(ExperimentSpec.model_json_schema(), indent=2)
