"""Name -> function registries: safety metrics, backup policies, and what a PettingZoo task
needs besides them (its action map, its outcome function).

A spec names its metrics and backup policy by string; this module is where those names live.
It sits in `dsmarl.core`, beneath the spec, so that a spec can be validated without importing
the shield.  The built-in names are reserved here; their implementations are attached by
`dsmarl.shield` when it is imported (the shield looks functions up, so it has always been
imported by then).  User code registers its own with the decorators, in a module that the spec
lists under `plugins:` so that it is imported before validation; replacing a built-in takes
`replace=True`, and the built-in then never overrides it.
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
        """Decorator: `@metrics.register("my_metric")` adds the function under `name`.

        The same function of the same file registering again (the file imported under a second
        module name, say as a plugin and by `import`) replaces the first; any other taken name
        needs replace=True."""

        def decorator(function: F) -> F:
            taken = name in self._functions or name in self._builtin
            if taken and not replace and not _same_source(self._functions.get(name), function):
                what = "a built-in" if name in self._builtin else "already registered"
                raise ValueError(
                    f"{self.kind} {name!r} is {what}; choose another name, or pass replace=True "
                    "to override it"
                )
            self._functions[name] = function
            return function

        return decorator

    def register_builtin(self, name: str) -> Callable[[F], F]:
        """Decorator for dsmarl's own implementations: a user's replacement, if any, wins."""
        if name not in self._builtin:
            raise ValueError(f"{name!r} is not a built-in {self.kind}")

        def decorator(function: F) -> F:
            self._functions.setdefault(name, function)
            return function

        return decorator

    def get(self, name: str) -> Callable[..., Any]:
        if name not in self._functions:
            raise KeyError(f"unknown {self.kind} {name!r}; known: {', '.join(self.names())}")
        return self._functions[name]

    def names(self) -> list[str]:
        return sorted(self._builtin | set(self._functions))

    def check(self, name: str) -> str:
        """`name`, if it is registered; else the ValueError a spec field reports."""
        if name not in self:
            known = ", ".join(self.names()) or "none (list a plugin that registers one)"
            raise ValueError(f"unknown {self.kind} {name!r}; registered: {known}")
        return name

    def __contains__(self, name: object) -> bool:
        return name in self._builtin or name in self._functions

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())


def _same_source(registered: Any, function: Any) -> bool:
    """Both the same function (qualified name) defined at the same line of the same file."""
    code, other = getattr(registered, "__code__", None), getattr(function, "__code__", None)
    return (
        code is not None
        and other is not None
        and (code.co_filename, code.co_firstlineno) == (other.co_filename, other.co_firstlineno)
        and registered.__qualname__ == function.__qualname__
    )


class MetricRegistry(Registry):
    """Safety metrics, each with the value at which its unsafety has happened (its contact value,
    design §4): a number, a function of the task's spec (the flocking task's depends on the agent
    radius), or None where the metric declares none. Eq. (1) keeps a threshold at or above it."""

    def __init__(self, kind: str, builtin: tuple[str, ...] = ()) -> None:
        super().__init__(kind, builtin)
        self._contact: dict[str, float | Callable[[Any], float] | None] = {}

    def register(
        self,
        name: str,
        *,
        replace: bool = False,
        contact: float | Callable[[Any], float] | None = None,
    ) -> Callable[[F], F]:
        """Decorator: `@metrics.register("my_metric", contact=0.0)`; `contact` is the metric's
        value at which the unsafety happens (None: it declares none)."""
        register = super().register(name, replace=replace)

        def decorator(function: F) -> F:
            registered = register(function)  # a refused name changes nothing, its contact neither
            self._contact[name] = contact
            return registered

        return decorator

    def register_builtin(
        self, name: str, *, contact: float | Callable[[Any], float] | None = None
    ) -> Callable[[F], F]:
        register = super().register_builtin(name)

        def decorator(function: F) -> F:
            registered = register(function)
            self._contact.setdefault(name, contact)
            return registered

        return decorator

    def contact(self, name: str, task: Any) -> float | None:
        """Metric `name`'s contact value on the task `task` (its env spec), or None."""
        self.get(name)  # an unknown name fails as get() says
        declared = self._contact.get(name)
        return float(declared(task)) if callable(declared) else declared


metrics = MetricRegistry("safety metric", builtin=("obstacle_clearance", "agent_clearance"))
backup_policies = Registry("backup policy", builtin=("repulsive_field",))
# A PettingZoo task's force <-> action conversion (`dsmarl.spec.action_maps.ActionMap` objects)
# and its real unsafety events and success (`dsmarl.spec.pettingzoo_env`, design §15).
action_maps = Registry("action map", builtin=("force",))
outcome_functions = Registry("outcome function")
# A task's own measures of an episode (`env.outcomes.measures`), beside success and unsafety.
episode_measures = Registry("episode measure")
# Vectorised implementations of a PettingZoo task's environment (`env.kernel`): a class
# `(task, num_envs, seed)` stepping all copies at once, with a module-level
# `unsupported(factory, kwargs) -> str | None` saying where it cannot stand for the factory.
env_kernels = Registry("environment kernel")

register_metric = metrics.register
register_backup_policy = backup_policies.register
register_action_map = action_maps.register


def register_outcomes(
    name: str, *, events: tuple[str, ...], replace: bool = False
) -> Callable[[F], F]:
    """Decorator: register a PettingZoo task's outcome function, which reports `events`.

    The function is `(observations, next_observations, infos, layout) -> StepOutcomes`
    (dsmarl.spec.pettingzoo_env); `events` names the real unsafeties it reports, so that a spec
    can be checked against them before anything runs.
    """
    if not events or len(set(events)) != len(events):
        raise ValueError(f"events must be distinct names, at least one; got {events!r}")
    register = outcome_functions.register(name, replace=replace)

    def decorator(function: F) -> F:
        function.events = tuple(events)  # type: ignore[attr-defined]
        return register(function)

    return decorator


def register_measures(
    name: str, *, aggregates: dict[str, str], replace: bool = False
) -> Callable[[F], F]:
    """Decorator: register a task's episode measures, `(observations, layout) -> {measure: (B,)}`
    evaluated on the observations after every step. `aggregates` says how each measure makes one
    number of an episode: "sum" over its steps, or "last" (its value at the final step)."""
    wrong = {key: how for key, how in aggregates.items() if how not in ("sum", "last")}
    if not aggregates or wrong:
        raise ValueError(f"aggregates must map measures to 'sum' or 'last'; got {aggregates!r}")
    register = episode_measures.register(name, replace=replace)

    def decorator(function: F) -> F:
        function.aggregates = dict(aggregates)  # type: ignore[attr-defined]
        return register(function)

    return decorator
