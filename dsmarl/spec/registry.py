"""Name -> function registries for safety metrics and backup policies.

A spec names its metrics and backup policy by string; this module is where those names live.
It sits in `dsmarl.spec` (the bottom layer) so that a spec can be validated without importing
the shield.  The built-in names are reserved here; their implementations are attached by
`dsmarl.shield` when it is imported.  User code registers its own with the decorators, in a
module that the spec lists under `plugins:` so that it is imported before validation.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])


class Registry:
    """A named table of functions; built-in names are known before their code is loaded."""

    def __init__(self, kind: str, builtin: tuple[str, ...] = ()) -> None:
        self.kind = kind
        self._builtin = frozenset(builtin)
        self._functions: dict[str, Callable[..., Any]] = {}

    def register(self, name: str, *, replace: bool = False) -> Callable[[F], F]:
        """Decorator: `@metrics.register("my_metric")` adds the function under `name`."""

        def decorator(function: F) -> F:
            if name in self._functions and not replace:
                raise ValueError(
                    f"{self.kind} {name!r} is already registered; pass replace=True to override"
                )
            self._functions[name] = function
            return function

        return decorator

    def get(self, name: str) -> Callable[..., Any]:
        if name not in self._functions:
            if name in self._builtin:
                # The built-ins are implemented in dsmarl.shield; importing it registers them.
                import importlib

                importlib.import_module("dsmarl.shield")
            if name not in self._functions:
                raise KeyError(f"unknown {self.kind} {name!r}; known: {', '.join(self.names())}")
        return self._functions[name]

    def names(self) -> list[str]:
        return sorted(self._builtin | set(self._functions))

    def __contains__(self, name: object) -> bool:
        return name in self._builtin or name in self._functions

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())


metrics = Registry("safety metric", builtin=("obstacle_clearance", "agent_clearance"))
backup_policies = Registry("backup policy", builtin=("repulsive_field",))

register_metric = metrics.register
register_backup_policy = backup_policies.register
