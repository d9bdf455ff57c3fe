"""Plugins: the modules a spec lists under `plugins:`, imported before validation (design §8).

An entry ending in `.py` is a file, relative to the spec file (absolute once loaded: a loaded
spec's plugin paths work from any working directory); any other entry is an importable module.
A file is imported under a name made of its stem and its content's hash, so the same code is
imported once however many specs name it (a run directory's copy, say), and two different
files of one stem do not shadow each other.

Importing a plugin runs its code. A spec one trains is one's own; a spec read from a run
directory (eval, render, report, resume) may come from anywhere, so its plugins are imported
only if the same code is already imported in this process (the spec being trained named it) or
plugins are trusted: `dsmarl ... --trust-plugins`, or DSMARL_TRUST_PLUGINS=1 (runs: design §9).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import ModuleType
from typing import Any

from dsmarl.spec.yaml_io import Location, error_at

TRUST_VARIABLE = "DSMARL_TRUST_PLUGINS"
_trusted = False


def plugins_trusted() -> bool:
    """Whether a run directory's plugins may be imported (--trust-plugins, or the variable)."""
    return _trusted or os.environ.get(TRUST_VARIABLE, "") not in ("", "0")


@contextmanager
def trusting_plugins(trust: bool = True) -> Iterator[None]:
    """`with trusting_plugins(flag):` a run directory's plugins are imported while inside."""
    global _trusted
    before, _trusted = _trusted, _trusted or trust
    try:
        yield
    finally:
        _trusted = before


def is_file_plugin(plugin: str) -> bool:
    return plugin.endswith(".py")


def resolve_plugin_files(plugins: Any, base_dir: Path) -> Any:
    """The entries with every file made absolute against `base_dir` (others left as they are)."""
    if not isinstance(plugins, list):
        return plugins  # validation reports the wrong type
    return [
        str((base_dir / p).resolve()) if isinstance(p, str) and is_file_plugin(p) else p
        for p in plugins
    ]


def file_hash(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def identity(plugin: str) -> str:
    """What a plugin is, wherever its file lies: a file by its content's hash, a module by name."""
    if is_file_plugin(plugin) and Path(plugin).is_file():
        return f"sha256:{file_hash(Path(plugin))}"
    return plugin


def _module_name(file: Path, prefix: str = "dsmarl_plugin") -> str:
    return f"{prefix}_{file.stem}_{file_hash(file)[:16]}"


def _imported(plugin: str, prefix: str = "dsmarl_plugin") -> bool:
    """True when importing `plugin` would run no code that has not run in this process, or
    only dsmarl's own (a task plugin it ships, such as dsmarl.envs.mpe.spread)."""
    if not is_file_plugin(plugin):
        return plugin in sys.modules or plugin.startswith("dsmarl.")
    file = Path(plugin)
    return file.is_file() and _module_name(file, prefix) in sys.modules


def import_plugins(
    plugins: Any, source: str, marks: dict[tuple, Location], trusted: bool = True
) -> None:
    """Import a spec's plugins (files absolute: `resolve_plugin_files`) so their registrations run.

    trusted=False (a spec from a run directory): refuse, naming them, the plugins whose code has
    not run in this process, unless plugins are trusted (`plugins_trusted`).
    """
    if not isinstance(plugins, list):
        return
    entries = [(i, p) for i, p in enumerate(plugins) if isinstance(p, str)]
    if not trusted and not plugins_trusted():
        foreign = [(i, p) for i, p in entries if not _imported(p)]
        if foreign:
            names = ", ".join(p for _, p in foreign)
            raise error_at(
                source, marks, ("plugins", foreign[0][0]),
                f"this run's spec names plugins whose code would run when imported: {names}; "
                f"pass --trust-plugins (or set {TRUST_VARIABLE}=1) if you trust where the run "
                "directory comes from",
            )  # fmt: skip
    for index, plugin in entries:
        try:
            _import_one(plugin)
        except Exception as error:  # a plugin's own error is the user's to see
            raise error_at(
                source, marks, ("plugins", index), f"cannot import plugin {plugin!r}: {error}"
            ) from None


def refuse_untrusted_factory(env: Any, source: str, marks: dict, base_dir: Path) -> None:
    """A run directory's spec (trusted=False): a PettingZoo task's factory file runs code when
    validation builds the environment, so it needs the trust a plugin file does, unless it has
    run in this process already."""
    if plugins_trusted() or not isinstance(env, dict) or not isinstance(env.get("factory"), str):
        return
    where = env["factory"].rpartition(":")[0]
    if not is_file_plugin(where):
        return
    if _imported(str((base_dir / where).resolve())):
        return
    raise error_at(
        source, marks, ("env", "factory"),
        f"this run's spec names an env factory file whose code would run when imported: "
        f"{where}; pass --trust-plugins (or set {TRUST_VARIABLE}=1) if you trust where the run "
        "directory comes from",
    )  # fmt: skip


def _import_one(plugin: str) -> None:
    if not is_file_plugin(plugin):
        importlib.import_module(plugin)
        return
    import_file(Path(plugin))


def import_file(file: Path, prefix: str = "dsmarl_plugin") -> ModuleType:
    """Import a .py file as a module named by its stem and content hash (imported once however
    many specs name it; two files of one stem do not shadow each other)."""
    if not file.is_file():
        raise ImportError(f"no such file {file}")
    name = _module_name(file, prefix)
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, file)
    if spec is None or spec.loader is None:
        raise ImportError(f"{file} cannot be imported as a module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]  # else a second load would take it as imported
        raise
    return module
