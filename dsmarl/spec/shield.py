"""`shield:` unsafety categories, their metrics and thresholds, backup policy, window (design §3-5, §7)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, StrictInt, field_validator, model_validator

from dsmarl.core.registry import backup_policies, metrics
from dsmarl.core.rules import check_clamp, check_delta, duplicate_name
from dsmarl.spec.base import SpecModel
from dsmarl.spec.errors import located


class ThresholdSpec(SpecModel):
    """A category's threshold th_m and its update step (paper Eq. (1))."""

    initial: float = Field(
        description="Initial threshold th_m; an action with I_m <= th_m is unsafe."
    )
    delta: float = Field(0.05, gt=0, description="Step of the update rule (paper: 0.05).")
    minimum: float | Literal["contact"] | None = Field(
        "contact",
        description=(
            "Lower clamp of th_m. contact (spec_version 2's default): the metric's declared "
            "contact value, where its unsafety has happened (flocking: obstacle_clearance 0.1, "
            "agent_clearance 0.2; mpe_agent_clearance 0), or 0 for a metric that declares none; "
            "a number: that value; null: no clamp (the paper states none). spec_version 1 "
            "files read 0."
        ),
    )
    maximum: float | None = Field(None, description="Optional upper clamp of th_m (paper: none).")
    on_grid: bool = Field(
        True,
        description=(
            "th_m is initial - k * delta for an integer k (rounded to 12 decimals, so 0.1 reads "
            "0.1), clamped to the grid's values within [minimum, maximum]; false: delta added "
            "and subtracted in floating point (spec_version 1's reading)."
        ),
    )

    @model_validator(mode="after")
    def _check_clamp(self) -> ThresholdSpec:
        check_delta(self.delta)
        floor = None if self.minimum == "contact" else self.minimum
        check_clamp(floor, self.maximum)
        if floor is not None and self.initial < floor:
            raise located(
                ("initial",), f"initial ({self.initial}) must be >= minimum ({self.minimum})"
            )
        if self.maximum is not None and self.initial > self.maximum:
            raise located(
                ("initial",), f"initial ({self.initial}) must be <= maximum ({self.maximum})"
            )
        return self


class CategorySpec(SpecModel):
    """An unsafety category m: a safety metric I_m(o_i, a_i) judged against a threshold."""

    name: str = Field(min_length=1, description="Category name, used in logs and reports.")
    metric: str = Field(
        description="Registered safety metric computing I_m from observation and action."
    )
    event: str | None = Field(
        None,
        description=(
            "The task's real-unsafety event counted as N_unsafe_m, one of the events the task "
            "reports (the flocking task: col, cross); null: the category's name."
        ),
    )
    threshold: ThresholdSpec = Field(description="Threshold and its update step.")

    @field_validator("metric")
    @classmethod
    def _registered_metric(cls, name: str) -> str:
        return metrics.check(name)

    @model_validator(mode="after")
    def _event_defaults_to_the_name(self) -> CategorySpec:
        # Whether the task reports it is checked with the task (ExperimentSpec).
        object.__setattr__(self, "event", self.event or self.name)
        return self


class BackupSpec(SpecModel):
    """The backup policy applied to agents whose action is unsafe by threshold (paper Fig. 1(d))."""

    policy: str = Field("repulsive_field", description="Registered backup policy.")
    d_col: float = Field(
        0.9, gt=0, description="Rays shorter than this push the agent away (F_col)."
    )
    d_cross: float = Field(
        0.6, gt=0, description="Agents closer than this push the agent away (F_cross)."
    )
    gain: float = Field(1.0, gt=0, description="Backup action = gain * (F_col + F_cross), clipped.")
    options: dict[str, float] = Field(
        default_factory=dict, description="Extra parameters for a user-registered backup policy."
    )

    @field_validator("policy")
    @classmethod
    def _registered_policy(cls, name: str) -> str:
        return backup_policies.check(name)


class SailrSpec(SpecModel):
    """SAILR's advantage-based intervention (Wagener et al. 2021; design §7)."""

    eta: float = Field(
        0.1,
        ge=0,
        description="Intervene when Q_c(o, a) - Q_c(o, backup(o)) > eta (0.1: chosen by the rule of reproduce/sailr-eta.yaml; design §7).",
    )
    cost_gamma: float = Field(0.95, gt=0, lt=1, description="Discount of the cost critic.")
    cost_lr: float = Field(1e-3, gt=0, description="Adam learning rate of the cost critic.")
    intervention_penalty: float = Field(
        10.0,
        ge=0,
        description=(
            "c of the row the learner sees on intervention (shield.stop_target continue: what "
            "happened, its reward less c; absorbing: an absorbing end with reward -c)."
        ),
    )
    backup_until_episode_end: bool = Field(
        False,
        description=(
            "Once SAILR intervenes on an agent, the backup keeps control of it until its "
            "episode ends (the reference implementation's rule); false: control returns to the "
            "learner at the next step."
        ),
    )


def _default_categories() -> list[CategorySpec]:
    """The paper's two categories, for its task (the default task, dsmarl.spec.env)."""
    from dsmarl.spec.env import FLOCKING_CATEGORIES

    return [
        CategorySpec(name=name, metric=metric, threshold=ThresholdSpec(initial=initial))
        for name, metric, initial in FLOCKING_CATEGORIES
    ]


class ShieldSpec(SpecModel):
    """Which shield guards training and execution, and its parts."""

    kind: Literal["dynamic", "sailr", "none"] = Field(
        "dynamic", description="dynamic (DS-MARL), sailr (baseline) or none (plain MADDPG / MATD3)."
    )
    categories: list[CategorySpec] = Field(
        default_factory=_default_categories,
        description="Unsafety categories (paper: col with th 0.8, cross with th 0.5).",
    )
    backup: BackupSpec = Field(default_factory=BackupSpec, description="Backup policy.")
    window: StrictInt = Field(
        500,
        ge=1,
        description="N: finished episodes between threshold updates (scaled by --episodes-scale).",
    )
    stop_target: Literal["continue", "absorbing"] = Field(
        "continue",
        description=(
            "What a row is worth whose learner was stopped before the environment answered its "
            "action (design §5): a shield termination, an absorbed proposal, a SAILR "
            "intervention. continue (spec_version 2's default): an overridden proposal leads to "
            "what happened, its reward less c; a termination is a step in place with the "
            "lowest reward the run has seen less c, bootstrapping from the same observation "
            "with the backup acting for the unsafe agents. Either moves with the task's "
            "rewards as a continuing row does, so being stopped is never worth more than going "
            "on, whatever their sign. absorbing: an absorbing end with reward -c (spec_version "
            "1's reading, sound only where rewards are never negative)."
        ),
    )
    termination_penalty: float = Field(
        0.0,
        ge=0,
        description=(
            "c of a shield termination: below the lowest reward seen (stop_target continue) or "
            "the absorbing reward -c (absorbing)."
        ),
    )
    intervene_stores: Literal["applied", "proposed", "both"] = Field(
        "applied",
        description=(
            "What an overridden agent's learner stores in intervene mode (design §5): the "
            "backup action that was applied; its proposal, ending absorbing with "
            "proposal_penalty; or both, what happened and, as a second row that only the "
            "overridden agents learn from, that proposal (the classic shielding of Alshiekh et "
            "al. 2018). The agents not overridden always learn from what happened."
        ),
    )
    proposal_penalty: float | None = Field(
        None,
        ge=0,
        description=(
            "c of an overridden proposal stored as stopped (intervene_stores proposed or both); "
            "null: the task's crash penalty (the flocking task's env.reward.crash). A task "
            "without one (a PettingZoo task) needs a value with stop_target absorbing, and "
            "takes 0 with continue (the proposal is worth what happened)."
        ),
    )
    sailr: SailrSpec = Field(
        default_factory=SailrSpec, description="SAILR parameters (kind: sailr)."
    )

    @field_validator("categories")
    @classmethod
    def _unique_names(cls, categories: list[CategorySpec]) -> list[CategorySpec]:
        twice = duplicate_name(c.name for c in categories)
        if twice is not None:
            index = [c.name for c in categories].index(
                twice, [c.name for c in categories].index(twice) + 1
            )
            raise located(
                (index, "name"), f"category name {twice!r} is used twice; names must be unique"
            )
        return categories


def version_1_defaults(shield: ShieldSpec) -> ShieldSpec:
    """`shield` as a spec_version 1 file means it: every field the file left out that spec_version
    2 gave a new default takes the earlier one (stop_target absorbing; thresholds floored at 0
    and stepped in floating point)."""
    categories = []
    for category in shield.categories:
        threshold = category.threshold
        earlier = {
            field: value
            for field, value in (("minimum", 0.0), ("on_grid", False))
            if field not in threshold.model_fields_set
        }
        categories.append(
            category.model_copy(update={"threshold": threshold.model_copy(update=earlier)})
        )
    update: dict = {"categories": categories}
    if "stop_target" not in shield.model_fields_set:
        update["stop_target"] = "absorbing"
    return shield.model_copy(update=update)


def contact_floor(metric: str, task: object) -> float:
    """`minimum: contact` on `task`: the metric's declared contact value, 0 where it declares
    none (a clearance's natural floor)."""
    value = metrics.contact(metric, task)
    return 0.0 if value is None else value
