"""The shield's plugins tried on the task's own first observations before anything runs
(dsmarl.shield.contract): `dsmarl spec validate` and `dsmarl train` refuse a metric or backup
that returns the wrong shape or a non-finite value, naming the spec's file, line and field."""

from __future__ import annotations

from pathlib import Path

from dsmarl.shield import DynamicShield
from dsmarl.shield.contract import ShieldContractError, probe_shield
from dsmarl.spec import ExperimentSpec, SpecError
from dsmarl.spec.yaml_io import error_at, parse_yaml

PROBE_ENVS = 2  # copies of the task whose first observations the plugins are tried on


def probe_spec_shield(spec: ExperimentSpec) -> None:
    """ShieldContractError where a metric or the backup of `spec`'s shield breaks its contract
    on the first observations of a few fresh copies of the task (the run's own environments and
    random streams are not touched)."""
    if spec.shield.kind == "none":
        return
    from dsmarl.envs import make_vec_env

    env = make_vec_env(spec.env, seed=spec.seed, num_envs=PROBE_ENVS)
    try:
        observations = env.reset()
        shield = DynamicShield.from_spec(spec.shield, spec.env)
        metrics = [category.metric for category in spec.shield.categories]
        probe_shield(shield, observations, metrics, spec.shield.backup.policy)
    finally:
        close = getattr(env, "close", None)
        if callable(close):
            close()


def probe_spec_file(spec: ExperimentSpec, path: str | Path) -> None:
    """`probe_spec_shield`, its finding as a SpecError at the field's line of the file `path`."""
    try:
        probe_spec_shield(spec)
    except ShieldContractError as error:
        _, marks = parse_yaml(Path(path).read_text(), str(path))
        raise error_at(str(path), marks, error.field, error.message) from None


__all__ = ["SpecError", "probe_spec_file", "probe_spec_shield"]
