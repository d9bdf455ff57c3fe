"""A PettingZoo task's parts beside its factory (design §15): the agents' motion model, where its
unsafety events and success come from, and what one step of its copies produced."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from pydantic import Field, field_validator, model_validator

from dsmarl.core.registry import episode_measures, outcome_functions
from dsmarl.spec.base import SpecModel

__all__ = ["MotionSpec", "OutcomesSpec", "StepOutcomes"]


class StepOutcomes(NamedTuple):
    """What one step of B copies of a task produced, per copy and agent."""

    events: dict[str, np.ndarray]  # event name -> (B, n) bool: agent i took part in that event
    success: np.ndarray  # (B,) bool: the success condition holds after this step


class MotionSpec(SpecModel):
    """The agent's own motion model, the "simple prior knowledge" metrics and backups use.

    A registered metric decides how to integrate it (MPE, for one, moves a position with the
    velocity from before the force acts); these are only its constants.
    """

    dt: float = Field(gt=0, description="Time step of the environment's integrator.")
    damping: float = Field(
        ge=0, lt=1, description="Velocity damping per step: v <- (1 - damping) v + ..."
    )
    sensitivity: float = Field(
        gt=0, description="Force multiplier: v += force * sensitivity / mass * dt."
    )
    mass: float = Field(gt=0, description="Mass of an agent.")
    max_speed: float | None = Field(
        None, gt=0, description="Speed is clipped to this after every step; null: no limit."
    )


class OutcomesSpec(SpecModel):
    """Where a task's real unsafety events and success come from: a registered function of
    (observations, next observations, infos), or keys of the agents' infos."""

    function: str | None = Field(
        None,
        description=(
            "Registered outcome function (dsmarl.spec.register_outcomes); it declares the "
            "events it reports."
        ),
    )
    events: dict[str, str] = Field(
        default_factory=dict,
        description="Without a function: event name -> key of a per-agent bool in infos[agent].",
    )
    success: str | None = Field(
        None,
        description=(
            "Without a function: key of a bool in infos[agent]; a copy succeeds when every "
            "agent's is true at its episode's last step."
        ),
    )

    measures: str | None = Field(
        None,
        description=(
            "Registered episode measures (dsmarl.core.registry.register_measures) that the "
            "final evaluation reports beside success and unsafety (mpe_spread: MPE's own)."
        ),
    )

    @field_validator("function")
    @classmethod
    def _registered(cls, name: str | None) -> str | None:
        return None if name is None else outcome_functions.check(name)

    @field_validator("measures")
    @classmethod
    def _registered_measures(cls, name: str | None) -> str | None:
        return None if name is None else episode_measures.check(name)

    @model_validator(mode="after")
    def _one_source(self) -> OutcomesSpec:
        if self.function is not None and (self.events or self.success is not None):
            raise ValueError("give either function, or events and success (info keys), not both")
        if self.function is None and (not self.events or self.success is None):
            raise ValueError(
                "name a registered outcome function, or info keys for events (at least one) "
                "and for success"
            )
        return self

    @property
    def event_names(self) -> tuple[str, ...]:
        if self.function is not None:
            return tuple(outcome_functions.get(self.function).events)
        return tuple(self.events)
