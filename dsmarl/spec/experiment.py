"""The whole experiment: one YAML spec (design §8)."""

from __future__ import annotations

import re
from typing import Literal

from pydantic import Field, StrictInt, field_validator, model_validator

from dsmarl.core.rules import check_band
from dsmarl.spec.base import SpecModel
from dsmarl.spec.env import EnvSpec
from dsmarl.spec.errors import located
from dsmarl.spec.learner import LearnerSpec
from dsmarl.spec.pettingzoo_env import TaskSpec, shield_issue
from dsmarl.spec.shield import ShieldSpec, contact_floor, version_1_defaults

SPEC_VERSION = 2  # the newest; every version in SPEC_VERSIONS is read
SPEC_VERSIONS = (1, 2)

# A run directory is named NAME-sSEED (training/run_dir.py), so a name must be one safe file
# name on every filesystem: no separator, no control character, no leading dot (hidden, or
# `..`) and no leading '-' (a shell would read the directory as an option).
NAME_MAX_LENGTH = 100
NAME_PATTERN = re.compile(rf"[A-Za-z0-9_][A-Za-z0-9._-]{{0,{NAME_MAX_LENGTH - 1}}}")


def file_name_problem(name: str) -> str | None:
    """None for a name that is safe as one file name; else what such a name must be."""
    if NAME_PATTERN.fullmatch(name) and ".." not in name:
        return None
    return (
        "letters, digits, '.', '_' and '-', starting with a letter, digit or '_', without "
        f"'..', at most {NAME_MAX_LENGTH} characters"
    )


class BandSpec(SpecModel):
    """The band of Eq. (1): rate <= lower loosens the threshold, rate > upper tightens it."""

    lower: float = Field(
        ge=0, le=1, description="Th_lower: an unsafety rate at or below it lowers th_m."
    )
    upper: float = Field(ge=0, le=1, description="Th_upper: an unsafety rate above it raises th_m.")

    @model_validator(mode="after")
    def _ordered(self) -> BandSpec:
        check_band(self.lower, self.upper)
        return self


class PhaseSpec(SpecModel):
    """One phase of training: a shield mode for a number of episodes."""

    mode: Literal["terminate", "intervene", "none"] = Field(
        description="terminate (paper phase 1), intervene (phase 2) or none (no shield)."
    )
    episodes: StrictInt = Field(
        ge=1, description="Training episodes in this phase (scaled by --episodes-scale)."
    )
    band: BandSpec | None = Field(
        None,
        description="Band of the threshold update in this phase; required by a dynamic shield.",
    )


def _paper_schedule() -> list[PhaseSpec]:
    return [
        PhaseSpec(mode="terminate", episodes=50_000, band=BandSpec(lower=0.03, upper=0.06)),
        PhaseSpec(mode="intervene", episodes=50_000, band=BandSpec(lower=0.015, upper=0.03)),
    ]


class EvaluationSpec(SpecModel):
    """Evaluation of the greedy policy (no exploration noise)."""

    episodes: StrictInt = Field(1000, ge=1, description="Episodes of the final evaluation.")
    every_windows: StrictInt = Field(
        20, ge=0, description="Periodic evaluation every this many windows; 0 disables it."
    )
    periodic_episodes: StrictInt = Field(
        100, ge=1, description="Episodes of each periodic evaluation."
    )
    final_thresholds: Literal["last", "conservative"] = Field(
        "last",
        description=(
            "The thresholds of the final shield: the last window's, or each category's largest "
            "over the last conservative_windows windows (design §12: delta 0.05 makes th_col "
            "flip between neighbouring values from window to window)."
        ),
    )
    conservative_windows: StrictInt = Field(
        10, ge=1, description="Windows the conservative final thresholds look back over."
    )
    periodic_unshielded: bool = Field(
        True,
        description=(
            "A shielded method's periodic evaluation also plays the same episodes without its "
            "shield (metrics.csv eval_unshielded_*), to show when a policy leans on its shield."
        ),
    )


class LoggingSpec(SpecModel):
    """What a run writes besides metrics.csv and eval.json."""

    checkpoint_every_minutes: float = Field(
        10.0,
        gt=0,
        description=(
            "Write a checkpoint at the end of the first window this many minutes of wall time "
            "after the last one (and at the end of the run, and on SIGTERM or SIGINT): at most "
            "this much work is lost to a SIGKILL or a machine fault. When checkpoints come "
            "changes no number."
        ),
    )
    checkpoint_every_windows: StrictInt | None = Field(
        None, ge=1, description="Also write a checkpoint every this many windows; null: none."
    )
    tensorboard: bool = Field(
        False, description="Also log to TensorBoard (needs tensorboard installed)."
    )
    keep_final_checkpoint: bool = Field(
        True,
        description=(
            "Keep checkpoints/latest.pt once the run has finished. It holds everything needed to "
            "continue, the replay buffer too (about 0.5 GB at the paper's budget); a finished run "
            "needs only checkpoints/policy.pt, which eval, render and the report read."
        ),
    )


class ExperimentSpec(SpecModel):
    """A DS-MARL experiment: task, learner, shield, phase schedule, evaluation and logging."""

    spec_version: Literal[1, 2] = Field(
        description=(
            "Version of the spec format; this release reads 1 and 2. 2: a stopped learner's row "
            "continues rather than absorbs (shield.stop_target continue) and "
            "thresholds stay on their grid at or above their metric's contact value; 1: the "
            "same fields with the earlier defaults (stop_target absorbing, minimum 0, "
            "on_grid false), so a spec file means what it meant when it was written."
        )
    )
    name: str = Field(
        description=(
            "Name of the experiment, which names its run directories (NAME-sSEED): letters, "
            "digits, '.', '_' and '-', starting with a letter, digit or '_', without '..', at "
            f"most {NAME_MAX_LENGTH} characters."
        )
    )
    seed: StrictInt = Field(0, ge=0, description="Seed of every random stream of the run.")
    threads: StrictInt | None = Field(
        None, ge=1, description="Torch and numba threads; null: the free cores of the machine."
    )
    plugins: list[str] = Field(
        default_factory=list,
        description="Python modules (or .py files) imported before validation, to register user metrics.",
    )
    env: TaskSpec = Field(
        default_factory=EnvSpec,
        description=(
            "The task: the flocking navigation task (the default), or any PettingZoo "
            "ParallelEnv with `kind: pettingzoo`."
        ),
    )
    learner: LearnerSpec = Field(default_factory=LearnerSpec, description="MADDPG / MATD3.")
    shield: ShieldSpec = Field(
        default_factory=ShieldSpec, description="The shield and its categories."
    )
    schedule: list[PhaseSpec] = Field(
        default_factory=_paper_schedule,
        min_length=1,
        description="Training phases in order (paper: terminate 50,000 then intervene 50,000).",
    )
    evaluation: EvaluationSpec = Field(default_factory=EvaluationSpec, description="Evaluation.")
    logging: LoggingSpec = Field(default_factory=LoggingSpec, description="Checkpoints and logs.")

    @field_validator("name", mode="after")
    @classmethod
    def _file_name_safe(cls, name: str) -> str:
        problem = file_name_problem(name)
        if problem is not None:
            raise ValueError(
                f"expected a name that is safe as a file name (it names the run directory): "
                f"{problem}; got {name!r}"
            )
        return name

    @model_validator(mode="after")
    def _shield_agrees_with_schedule(self) -> ExperimentSpec:
        kind = self.shield.kind
        for index, phase in enumerate(self.schedule):
            mode = ("schedule", index, "mode")
            if kind == "none" and phase.mode != "none":
                raise located(
                    mode,
                    f"mode {phase.mode!r} needs a shield, but shield.kind is 'none'; give a schedule of 'none' phases (the default schedule is the paper's terminate + intervene)",
                )
            if kind == "sailr" and phase.mode == "terminate":
                raise located(
                    mode, "SAILR intervenes and never terminates; use mode 'intervene' or 'none'"
                )
            if kind == "dynamic" and phase.mode != "none" and phase.band is None:
                raise located(
                    ("schedule", index),
                    f"a {phase.mode} phase of a dynamic shield needs a band, e.g. band: {{lower: 0.03, upper: 0.06}}",
                )
        if kind == "dynamic" and not self.shield.categories:
            raise located(("shield", "categories"), "a dynamic shield needs at least one category")
        issue = shield_issue(self.env, self.shield)
        if issue is not None:
            raise located(*issue)
        if self.spec_version == 1:
            object.__setattr__(self, "shield", version_1_defaults(self.shield))
        self._check_contact_floors()
        self._check_proposal_penalty()
        return self

    def _check_contact_floors(self) -> None:
        """A threshold that starts below its floor (the metric's contact value) is refused."""
        for index, category in enumerate(self.shield.categories):
            threshold = category.threshold
            if threshold.minimum != "contact":
                continue
            floor = contact_floor(category.metric, self.env)
            if threshold.initial < floor:
                raise located(
                    ("shield", "categories", index, "threshold", "initial"),
                    f"initial ({threshold.initial}) is below {category.metric}'s contact value "
                    f"({floor}), where its unsafety has already happened; raise it, or set "
                    "threshold.minimum (a number, or null for no floor)",
                )

    def _check_proposal_penalty(self) -> None:
        """proposal_penalty only where a proposal is absorbed, and a penalty wherever one is."""
        shield, field = self.shield, ("shield", "proposal_penalty")
        absorbs = (
            shield.kind == "dynamic"
            and shield.intervene_stores != "applied"
            and any(phase.mode == "intervene" for phase in self.schedule)
        )
        if shield.proposal_penalty is not None and not absorbs:
            raise located(
                field,
                "proposal_penalty is the penalty of an overridden proposal stored as absorbing, "
                "which this spec never stores (that needs shield.kind 'dynamic', "
                "intervene_stores 'proposed' or 'both', and an intervene phase); remove it"
                + (
                    " (SAILR's is shield.sailr.intervention_penalty)"
                    if shield.kind == "sailr"
                    else ""
                ),
            )
        if (
            absorbs
            and shield.proposal_penalty is None
            and self.env.crash_penalty is None
            and shield.stop_target == "absorbing"
        ):
            raise located(
                field,
                f"intervene_stores {shield.intervene_stores!r} stores an overridden proposal as "
                "absorbing with a penalty, and this task has no crash penalty to default to; "
                "set proposal_penalty (a number >= 0, of the order of an episode's return)",
            )

    @property
    def absorbed_proposal_penalty(self) -> float:
        """The reward -penalty of an overridden proposal's absorbing row (credit, design §5)."""
        if self.shield.proposal_penalty is not None:
            return self.shield.proposal_penalty
        crash = self.env.crash_penalty
        return 0.0 if crash is None else crash  # None only with stop_target continue (validated)

    def threshold_floors(self) -> list[float | None]:
        """Each category's resolved threshold.minimum: `contact` read from its metric."""
        return [
            contact_floor(c.metric, self.env) if c.threshold.minimum == "contact"
            else c.threshold.minimum
            for c in self.shield.categories
        ]  # fmt: skip

    @property
    def timeline(self):
        """`schedule:` on the episode axis: which phase an episode is in, and its band
        (dsmarl.core.phase_timeline.PhaseTimeline)."""
        from dsmarl.core.phase_timeline import PhaseTimeline

        return PhaseTimeline(self.schedule)

    @property
    def total_episodes(self) -> int:
        return self.timeline.total_episodes

    def same_experiment(self, other: ExperimentSpec) -> bool:
        """Equal in every field that changes a number (a recipe's runs, design §11)."""
        return self.numbers_only() == other.numbers_only()

    def numbers_only(self) -> ExperimentSpec:
        """This spec without what changes no number: its `name` (a label), its `logging` (when
        checkpoints come, TensorBoard), a deprecated `learner.device` (the device is the run's),
        where its plugin and factory files lie (their content counts), and
        SAILR's settings where the shield is not SAILR's (a resolved spec records them for every
        kind)."""
        from dsmarl.spec.plugins import identity
        from dsmarl.spec.shield import SailrSpec

        update: dict = {
            "name": "-",
            "logging": LoggingSpec(),
            "plugins": [identity(plugin) for plugin in self.plugins],
            # the device is the run's, not the experiment's (a run may move between machines)
            "learner": self.learner.model_copy(update={"device": None}),
        }
        shield = self.shield
        if shield.kind != "sailr":
            shield = shield.model_copy(update={"sailr": SailrSpec()})
        if shield.kind == "none":  # nothing is stopped
            shield = shield.model_copy(update={"stop_target": "continue"})
        if shield.kind != "dynamic":  # no threshold moves: its floor and grid change nothing
            shield = shield.model_copy(update={"categories": [
                c.model_copy(update={"threshold": c.threshold.model_copy(
                    update={"minimum": "contact", "on_grid": True}
                )})
                for c in shield.categories
            ]})  # fmt: skip
        update["shield"] = shield
        update["spec_version"] = 2  # its fields are resolved: the version adds nothing
        where, sep, name = getattr(self.env, "factory", "").rpartition(":")
        if sep and where.endswith(".py"):  # a factory file: its content counts, not its place
            update["env"] = self.env.model_copy(update={"factory": f"{identity(where)}:{name}"})
        return self.model_copy(update=update)
