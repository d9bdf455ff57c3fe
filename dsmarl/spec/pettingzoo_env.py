"""`env: {kind: pettingzoo, ...}`: any PettingZoo ParallelEnv as a task (design §15).

A spec's `env` is either the flocking task (`dsmarl.spec.env.EnvSpec`, the default) or this:

    env:
      kind: pettingzoo
      factory: mpe2.simple_spread_v4:parallel_env   # module:callable, or path/to/file.py:callable
      kwargs: {N: 3, max_cycles: 25, continuous_actions: true}
      num_envs: 8                                   # copies stepped side by side in training
      observation: {velocity: [0, 2], others: [10, 14]}   # named slices [start, stop)
      constants: {agent_size: 0.15}                 # read by metrics, backups, outcomes
      action_map: mpe_continuous                    # registered force <-> action conversion
      motion: {dt: 0.1, damping: 0.25, sensitivity: 5.0, mass: 1.0}
      outcomes: {function: mpe_spread}              # registered (obs, next obs, infos) function
                                                    # or {events: {cross: key}, success: key}

Validation builds the environment once and plays one episode of sampled actions: observation
and action spaces must be 1-D Boxes of one shape for every agent, every agent must stay from
reset to the episode's end, the slices must fit the observation and the action map the action
space; anything else is an error naming the field.  What the probe learnt (the agents, the
observation size) is kept with the model, not written into the resolved spec.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    Field,
    PrivateAttr,
    StrictInt,
    ValidationError,
    WrapValidator,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from dsmarl.core.layout import SliceLayout
from dsmarl.core.registry import action_maps, env_kernels, episode_measures, outcome_functions
from dsmarl.spec import action_maps as _builtin_action_maps  # noqa: F401  (registers "force")
from dsmarl.spec.base import SpecModel
from dsmarl.spec.env import EnvSpec
from dsmarl.spec.errors import located
from dsmarl.spec.pettingzoo_probe import (
    PROBE_STEPS,
    ProbeError,
    TaskShape,
    check_slices,
    probe_task,
    resolve_factory,
)
from dsmarl.spec.pettingzoo_task_parts import MotionSpec, OutcomesSpec, StepOutcomes
from dsmarl.spec.plugins import identity

__all__ = [
    "PROBE_STEPS",
    "MotionSpec",
    "OutcomesSpec",
    "PettingZooEnvSpec",
    "StepOutcomes",
    "TaskShape",
    "TaskSpec",
    "resolve_factory",
    "shield_issue",
    "spec_directory",
]

_SPEC_DIRECTORY: ContextVar[Path | None] = ContextVar("dsmarl_spec_directory", default=None)


@contextmanager
def spec_directory(path: Path) -> Iterator[None]:
    """While validating a spec file, a factory `file.py:callable` resolves relative to `path`."""
    token = _SPEC_DIRECTORY.set(Path(path))
    try:
        yield
    finally:
        _SPEC_DIRECTORY.reset(token)


# (factory module or file content hash, callable) -> the callable validation built the task with, in this
# process (a spec sent to a worker process resolves its factory there)
_VALIDATED_FACTORIES: dict[tuple[str, str], Callable[..., Any]] = {}


class PettingZooEnvSpec(SpecModel):
    """A PettingZoo ParallelEnv as the task: Box spaces, every agent alive the whole episode."""

    kind: Literal["pettingzoo"] = Field(description="pettingzoo: a PettingZoo ParallelEnv.")
    factory: str = Field(
        min_length=3,
        description=(
            "module:callable, or path/to/file.py:callable relative to the spec, returning a "
            "PettingZoo ParallelEnv when called with kwargs."
        ),
    )
    kwargs: dict[str, Any] = Field(
        default_factory=dict, description="Keyword arguments of the factory."
    )
    num_envs: StrictInt = Field(
        8, ge=1, description="Copies of the environment stepped side by side (B) in training."
    )
    observation: dict[str, tuple[StrictInt, StrictInt]] = Field(
        min_length=1,
        description=(
            "Named slices [start, stop) of every agent's observation that metrics, backups and "
            "outcome functions read (velocity and position: A entries, A the size of the "
            "force; others: the other agents' relative positions, A per agent)."
        ),
    )
    constants: dict[str, float] = Field(
        default_factory=dict,
        description="Constants of the task that metrics, backups and outcomes read (layout.constants).",
    )
    action_map: str = Field(
        description=(
            "Registered action map: how the learners' and the shield's force (A numbers per "
            "agent) maps onto the environment's actions; force: the action is the force."
        )
    )
    motion: MotionSpec = Field(description="The agent's motion model.")
    outcomes: OutcomesSpec = Field(description="Real unsafety events and success.")
    kernel: str | None = Field(
        None,
        description=(
            "A registered vectorised implementation of the factory's environment that steps "
            "all copies at once (mpe_spread: mpe2.simple_spread_v4 in numba, the same numbers; "
            "design §15); null: the copies are stepped one after the other."
        ),
    )

    _task: TaskShape | None = PrivateAttr(None)
    _layout: SliceLayout | None = PrivateAttr(None)
    _factory_key: tuple[str, str] | None = PrivateAttr(None)

    @field_validator("factory")
    @classmethod
    def _absolute_file(cls, target: str) -> str:
        """A factory file is made absolute (against the spec's directory), as plugin files are,
        so that a loaded spec works from any working directory."""
        where, sep, name = target.rpartition(":")
        if sep and where.endswith(".py") and not Path(where).is_absolute():
            return f"{((_SPEC_DIRECTORY.get() or Path.cwd()) / where).resolve()}:{name}"
        return target

    @field_validator("action_map")
    @classmethod
    def _registered_map(cls, name: str) -> str:
        return action_maps.check(name)

    @field_validator("kernel")
    @classmethod
    def _registered_kernel(cls, name: str | None) -> str | None:
        return None if name is None else env_kernels.check(name)

    @model_validator(mode="after")
    def _kernel_fits(self) -> PettingZooEnvSpec:
        if self.kernel is not None:
            kernel = env_kernels.get(self.kernel)
            problem = _kernel_problem(kernel, self.factory, self.kwargs)
            if problem is not None:
                raise located(("kernel",), problem)
        return self

    @model_validator(mode="after")
    def _probe(self) -> PettingZooEnvSpec:
        try:
            task = probe_task(self.factory, self.kwargs, action_maps.get(self.action_map))
        except ProbeError as error:
            raise located(error.field, error.message) from None
        check_slices(
            self.observation,
            task,
            action_maps.get(self.action_map).force_dim_for(task.action_shape),
        )
        self._task = task
        # every copy is built by the callable validation probed, even if its file has changed
        # since (a file's module is named by its content)
        where, _, name = self.factory.rpartition(":")
        self._factory_key = (identity(where), name)  # the same for a run's copy of the file
        _VALIDATED_FACTORIES[self._factory_key] = resolve_factory(self.factory)
        self._layout = SliceLayout.of(
            len(task.agents), task.obs_dim, self.observation, self.constants
        )
        return self

    # -- what the rest of dsmarl reads -------------------------------------------------------
    @property
    def task(self) -> TaskShape:
        assert self._task is not None  # set by validation
        return self._task

    @property
    def n_agents(self) -> int:
        return len(self.task.agents)

    @property
    def obs_dim(self) -> int:
        return self.task.obs_dim

    @property
    def action_dim(self) -> int:
        """A: the size of the force the learners act in and the shield judges."""
        return self.action_map_object().force_dim_for(self.task.action_shape)

    @property
    def events(self) -> tuple[str, ...]:
        """The real unsafety events this task reports."""
        return self.outcomes.event_names

    def measure_function(self):
        """The task's registered episode measures, or None."""
        name = self.outcomes.measures
        return None if name is None else episode_measures.get(name)

    @property
    def crash_penalty(self) -> None:
        """A PettingZoo task names no crash penalty: shield.proposal_penalty gives one."""
        return None

    def layout(self) -> SliceLayout:
        assert self._layout is not None  # set by validation
        return self._layout

    def action_map_object(self):
        """The registered `ActionMap` (dsmarl.spec.action_maps)."""
        return action_maps.get(self.action_map)

    def make_env(self) -> Any:
        """A new environment from the factory and its kwargs."""
        factory = _VALIDATED_FACTORIES.get(self._factory_key) or resolve_factory(self.factory)
        return factory(**self.kwargs)

    def shield_context_fields(self) -> dict[str, Any]:
        """The fields of a `dsmarl.shield.ShieldContext` for this task."""
        motion = self.motion
        bound = float(self.action_map_object().force_bound)
        return {
            "layout": self.layout(),
            "dt": float(motion.dt),
            "damping": float(motion.damping),
            "sensitivity": float(motion.sensitivity),
            "mass": float(motion.mass),
            "max_speed": math.inf if motion.max_speed is None else float(motion.max_speed),
            "action_low": -bound,
            "action_high": bound,
            "action_dim": self.action_dim,
        }

    def step_outcomes(
        self,
        observations: np.ndarray,
        next_observations: np.ndarray,
        infos: Sequence[Mapping[str, Mapping[str, Any]]],
    ) -> StepOutcomes:
        """Events and success of one step of B copies: observations (B, n, D) before and after
        it, infos[b] the copy's per-agent info dicts."""
        if self.outcomes.function is not None:
            function = outcome_functions.get(self.outcomes.function)
            return function(observations, next_observations, infos, self.layout())
        agents = self.task.agents

        def flags(key: str) -> np.ndarray:
            return np.array(
                [[bool(info[a].get(key, False)) for a in agents] for info in infos], dtype=bool
            ).reshape(len(infos), len(agents))

        events = {event: flags(key) for event, key in self.outcomes.events.items()}
        return StepOutcomes(events, flags(self.outcomes.success).all(axis=1))


def _kernel_problem(kernel: Any, factory: str, kwargs: dict[str, Any]) -> str | None:
    import sys

    return sys.modules[kernel.__module__].unsupported(factory, kwargs)


# ------------------------------------------------------------------------ the env's discriminator


def _validate_task(value: Any, handler: Callable[[Any], Any]) -> Any:
    """`env:` is the flocking task unless it says `kind: pettingzoo`.

    Dispatched by hand rather than as a pydantic tagged union so that error locations read
    `env.factory`, not `env.pettingzoo.factory`, and unknown keys are suggested from the right
    model.
    """
    if isinstance(value, EnvSpec | PettingZooEnvSpec):
        return value
    kind = value.get("kind", "flocking") if isinstance(value, dict) else "flocking"
    if kind == "flocking":
        if isinstance(value, dict):  # the flocking task's spec is written without its kind
            value = {key: item for key, item in value.items() if key != "kind"}
        return EnvSpec.model_validate(value)
    if kind != "pettingzoo":
        raise located(
            ("kind",),
            f"unknown env kind {kind!r}; expected 'flocking' (the default) or 'pettingzoo'",
        )
    try:
        return PettingZooEnvSpec.model_validate(value)
    except ValidationError as error:
        raise _with_own_key_hints(error) from None


def _with_own_key_hints(error: ValidationError) -> ValidationError:
    """The errors again, each unknown key described against PettingZooEnvSpec's fields."""
    from dsmarl.spec.yaml_io import _describe as describe_error  # the loader's own wording

    details = []
    for item in error.errors(include_url=False):
        context = dict(item.get("ctx") or {})
        if item["type"] == "extra_forbidden":
            context["message"] = describe_error(item, PettingZooEnvSpec)
            kind = "unknown_key"
        else:
            context.setdefault("message", item["msg"])
            kind = item["type"]
        details.append(
            {
                "type": PydanticCustomError(kind, "{message}", context),
                "loc": item["loc"],
                "input": item.get("input"),
            }
        )
    return ValidationError.from_exception_data(error.title, details)


TaskSpec = Annotated[EnvSpec | PettingZooEnvSpec, WrapValidator(_validate_task)]


# What reads the flocking task's rangefinders, which no PettingZoo task has.
FLOCKING_ONLY = {"obstacle_clearance": "metric", "repulsive_field": "backup policy"}


def shield_issue(env: Any, shield: Any) -> tuple[tuple, str] | None:
    """(field path in the spec, message) of the first part of `shield` the task cannot serve:
    a category counting an event the task does not report, or (for a shield that uses them) a
    metric or backup written for the flocking task's rays.  None when all fit."""
    events = env.events
    for index, category in enumerate(shield.categories):
        if category.event not in events:
            return ("shield", "categories", index, "event"), (
                f"category {category.name!r} counts event {category.event!r}, which the task "
                f"does not report; it reports {', '.join(events)} (set the category's event to "
                "one of them)"
            )
    if env.kind == "flocking" or shield.kind == "none":
        return None
    rays = "reads the flocking task's rangefinders, which a PettingZoo task does not have"
    for index, category in enumerate(shield.categories):
        if category.metric in FLOCKING_ONLY:
            return ("shield", "categories", index, "metric"), (
                f"metric {category.metric!r} {rays}; name one written for the task"
            )
    if shield.backup.policy in FLOCKING_ONLY:
        return ("shield", "backup", "policy"), (
            f"backup policy {shield.backup.policy!r} {rays}; name one written for the task "
            "(e.g. mpe_repulsive_field)"
        )
    return None
