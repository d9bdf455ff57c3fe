"""A run's copies of the plugin files its spec names, and of a PettingZoo task's factory file:
RUN/plugins/NAME.py (design §9).

The run's spec.yaml names the copies (`plugins/NAME.py`, relative to the run directory) and the
manifest their SHA-256, so eval, render, report and resume need nothing outside the directory
and work from any working directory, after it is moved or copied. Importable module names stay
as they are: they are not files of the spec's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from dsmarl.spec import ExperimentSpec
from dsmarl.spec.plugins import file_hash, is_file_plugin
from dsmarl.training.run_dir import PLUGINS, RunDir


class PluginCopyError(ValueError):
    """The spec's plugin files cannot be copied into, or do not match, the run directory."""


@dataclass(frozen=True)
class PluginCopy:
    source: Path  # the file the spec names
    name: str  # its copy: RUN/plugins/<name>
    sha256: str

    @property
    def entry(self) -> str:
        """How the run's spec.yaml names the copy."""
        return f"{PLUGINS}/{self.name}"


def plan_copies(spec: ExperimentSpec) -> tuple[ExperimentSpec, list[PluginCopy]]:
    """The spec as the run directory stores it (plugin files, and a PettingZoo task's factory
    file, named by their copies), and the copies to make. The spec's files are absolute
    (dsmarl.spec.load_spec makes them so)."""
    copies: dict[str, PluginCopy] = {}
    entries = []
    for plugin in spec.plugins:
        if not is_file_plugin(plugin):
            entries.append(plugin)
            continue
        entries.append(_add_copy(copies, Path(plugin), f"plugin {plugin}").entry)
    stored = spec.model_copy(update={"plugins": entries})
    where, _, name = getattr(spec.env, "factory", "").rpartition(":")
    if is_file_plugin(where):
        copy = _add_copy(copies, Path(where), f"env factory {spec.env.factory}")
        env = spec.env.model_copy(update={"factory": f"{copy.entry}:{name}"})
        stored = stored.model_copy(update={"env": env})
    return stored, list(copies.values())


def _add_copy(copies: dict[str, PluginCopy], source: Path, what: str) -> PluginCopy:
    if not source.is_file():
        raise PluginCopyError(f"{what}: no such file")
    copy = PluginCopy(source, source.name, file_hash(source))
    other = copies.get(copy.name)
    if other is not None and other.source.resolve() != source.resolve():
        raise PluginCopyError(
            f"{other.source} and {source} share the file name {copy.name}; a run directory "
            "keeps one copy of each, so rename one of them"
        )
    copies[copy.name] = copy
    return copy


def check_copies(run: RunDir, copies: list[PluginCopy]) -> None:
    """Before a resume: the run's copies are the spec's plugin files, byte for byte."""
    for copy in copies:
        held = run.plugins_dir / copy.name
        if not held.is_file():
            raise PluginCopyError(f"{run} lacks {copy.entry}, its copy of plugin {copy.source}")
        if file_hash(held) != copy.sha256:
            raise PluginCopyError(
                f"{held} differs from the plugin {copy.source} that the spec names (changed "
                "since the run started?); a resume runs the same plugin code, so restore it"
            )


def write_copies(run: RunDir, copies: list[PluginCopy]) -> dict[str, str]:
    """Copy the plugin files into the run directory; return {copy: sha256} for the manifest."""
    for copy in copies:
        run.write_plugin(copy.name, copy.source.read_bytes())
    return {copy.entry: copy.sha256 for copy in copies}
