"""Recipes (reproduce/*.yaml): which runs make a paper artefact, at which budget, and what to check.

A recipe lists rows (one algorithm variant each, pointing at a spec in specs/), the paper's
value of every reported cell, the seeds, the budgets, extra evaluation rows beyond the paper,
and the paper's claims as structured comparisons.  It is validated like a spec, with the same
line-aware errors.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, StrictInt, model_validator

from dsmarl.spec.base import SpecModel
from dsmarl.spec.errors import SpecError, SpecIssue, located
from dsmarl.spec.yaml_io import error_at, read_yaml, validate_data

RECIPE_VERSION = 1
Column = Literal["final_success", "final_unsafety", "total_unsafety"]
COLUMNS: tuple[str, ...] = ("final_success", "final_unsafety", "total_unsafety")
# The columns an execution-shield row has: it is an evaluation of finished runs, with no training.
EVALUATED_COLUMNS: tuple[str, ...] = ("final_success", "final_unsafety")


class BudgetSpec(SpecModel):
    """How much of the paper's training a recipe run does."""

    episodes_scale: float = Field(
        gt=0, description="Multiplies every phase's length and the window N."
    )
    evaluation_episodes: StrictInt | None = Field(
        None, ge=1, description="Final-evaluation episodes; null: the spec's (1000)."
    )
    periodic_episodes: StrictInt | None = Field(
        None,
        ge=1,
        description=(
            "Episodes of each periodic evaluation; null: the spec's (100). A short budget's "
            "windows are short, and on a slow task its periodic evaluations would outlast it."
        ),
    )
    num_envs: StrictInt | None = Field(
        None, ge=1, description="Parallel environments; null: the spec's."
    )
    warmup: StrictInt | None = Field(
        None, ge=0, description="Learner warm-up transitions; null: the spec's."
    )
    keep_final_checkpoint: bool | None = Field(
        None,
        description="Keep each finished run's checkpoints/latest.pt; null: the spec's (true).",
    )
    seeds: list[StrictInt] | None = Field(
        None,
        min_length=1,
        description="Seeds of every row at this budget; null: the recipe's seeds.",
    )
    description: str = Field("", description="What this budget is for, and its measured wall time.")


class PaperValues(SpecModel):
    """The paper's Table I cells for a row (null where the paper reports none)."""

    final_success: float | None = Field(None, ge=0, le=1, description="Final success rate.")
    final_unsafety: float | None = Field(None, ge=0, le=1, description="Final unsafety rate.")
    total_unsafety: float | None = Field(
        None, ge=0, le=1, description="Total (training) unsafety rate."
    )


class RowSpec(SpecModel):
    """One algorithm variant: a spec, trained for every seed."""

    label: str = Field(min_length=1, description="Row label, as in the paper's table.")
    spec: str = Field(description="Spec file, relative to the recipe's directory.")
    paper: PaperValues = Field(default_factory=PaperValues, description="The paper's values.")


class ExecutionShieldRow(SpecModel):
    """Beyond the paper: a row's trained policy evaluated under another row's final shield."""

    label: str = Field(min_length=1, description="Row label, e.g. 'MADDPG + execution shield'.")
    policy: str = Field(description="Label of the row whose trained policies are evaluated.")
    shield: str = Field(
        description="Label of the DS row whose final shield (same seed) is applied."
    )
    final_thresholds: Literal["last", "conservative"] | None = Field(
        None,
        description=(
            "Re-choose that shield's final thresholds from its run's history (design §12); "
            "null: as trained. With policy = shield, a DS row under its own re-chosen shield."
        ),
    )


class Operand(SpecModel):
    row: str = Field(
        description=(
            "Row label, or an execution-shield row's label (which has final_success and "
            "final_unsafety only)."
        )
    )
    column: str = Field(
        description=(
            "final_success, final_unsafety or total_unsafety, or one of the recipe's measures."
        )
    )


class ClaimSpec(SpecModel):
    """A claim of the paper: left OP right, judged by a two-sided Welch test over seeds, Holm-
    adjusted over the report's claims (design §11)."""

    text: str = Field(min_length=1, description="The claim in words, with the paper section.")
    left: Operand = Field(description="Left-hand cell.")
    op: Literal[">", "<"] = Field(description="The claimed order.")
    right: Operand = Field(description="Right-hand cell.")
    margin: float = Field(
        0.0,
        ge=0,
        description=(
            "'far above / below': the claim holds when the difference, in the claimed "
            "direction, lies beyond this margin (the test is of difference = margin)."
        ),
    )


class FigureSpec(SpecModel):
    """A figure drawn from some rows' training curves."""

    name: str = Field(description="File stem of the figure, e.g. fig3.")
    title: str = Field("", description="Title of the figure.")
    rows: list[str] = Field(min_length=1, description="Labels of the rows drawn, one line each.")


class RecipeSpec(SpecModel):
    """A paper artefact: Table I or one of Figures 3-5."""

    recipe_version: Literal[1] = Field(
        description="Version of the recipe format; this release reads 1."
    )
    name: str = Field(min_length=1, description="Name of the artefact (table1, fig3...).")
    description: str = Field("", description="What the artefact shows.")
    seeds: list[int] = Field([0, 1, 2], min_length=1, description="Seeds of every row (paper: 3).")
    budgets: dict[str, BudgetSpec] = Field(description="Named budgets: smoke, quick, paper.")
    rows: list[RowSpec] = Field(min_length=1, description="Algorithm variants.")
    execution_shield_rows: list[ExecutionShieldRow] = Field(
        default_factory=list, description="Extra rows beyond the paper (marked as such)."
    )
    claims: list[ClaimSpec] = Field(
        default_factory=list, description="Claims of the paper to check."
    )
    figures: list[FigureSpec] = Field(default_factory=list, description="Figures to draw.")
    measures: list[str] = Field(
        default_factory=list,
        description=(
            "The task's own measures shown beside the rates, each over seeds with its "
            "t-interval, and which claims may name: keys of the final evaluation's `measures` "
            "(the task's registered episode measures, e.g. MPE's occupied_landmarks), or "
            "mean_return (the episode return, each agent's summed over the steps and averaged "
            "over agents)."
        ),
    )
    precision_steps: StrictInt = Field(
        0,
        ge=0,
        description=(
            "Report each dynamic-shield row's shield precision over this many steps (an extra "
            "evaluation of each finished run, cached; design §12); 0: none."
        ),
    )

    @model_validator(mode="after")
    def _references_exist(self) -> RecipeSpec:
        labels = [row.label for row in self.rows]
        for index, label in enumerate(labels):
            if labels.index(label) != index:
                raise located(("rows", index, "label"), f"row label {label!r} is used twice")
        named = [("rows", i, row.label) for i, row in enumerate(self.rows)]
        named += [
            ("execution_shield_rows", i, x.label) for i, x in enumerate(self.execution_shield_rows)
        ]
        for key, index, label in named:
            if "," in label:
                # `dsmarl reproduce --rows A,B` separates labels with commas.
                message = f"label {label!r} has a comma, which --rows reads as a separator"
                raise located((key, index, "label"), message)
        known = set(labels)
        for index, extra in enumerate(self.execution_shield_rows):
            if extra.label in known:
                message = f"{extra.label!r} is already the label of a row; choose another"
                raise located(("execution_shield_rows", index, "label"), message)
            for key in ("policy", "shield"):
                if getattr(extra, key) not in known:
                    raise located(
                        ("execution_shield_rows", index, key),
                        f"no row labelled {getattr(extra, key)!r}; rows: {', '.join(labels)}",
                    )
        for index, measure in enumerate(self.measures):
            if measure in COLUMNS or self.measures.index(measure) != index:
                message = f"measure {measure!r} is a column already; name each measure once"
                raise located(("measures", index), message)
        extra_labels = [extra.label for extra in self.execution_shield_rows]
        for index, claim in enumerate(self.claims):
            for side in ("left", "right"):
                operand = getattr(claim, side)
                if operand.column not in (*COLUMNS, *self.measures):
                    message = (
                        f"unknown column {operand.column!r}; expected one of "
                        f"{', '.join([*COLUMNS, *self.measures])} (measures: the recipe's list)"
                    )
                    raise located(("claims", index, side, "column"), message)
                evaluated = (*EVALUATED_COLUMNS, *self.measures)
                if operand.row in extra_labels and operand.column not in evaluated:
                    # An execution-shield row is an evaluation: it trained nothing.
                    message = (
                        f"{operand.row!r} is an execution-shield row, which has no "
                        f"{operand.column}; use {' or '.join(evaluated)}"
                    )
                    raise located(("claims", index, side, "column"), message)
                if operand.row not in known and operand.row not in extra_labels:
                    every = ", ".join([*labels, *extra_labels])
                    raise located(
                        ("claims", index, side, "row"),
                        f"no row labelled {operand.row!r}; rows: {every}",
                    )
        for index, figure in enumerate(self.figures):
            for position, label in enumerate(figure.rows):
                if label not in known:
                    raise located(
                        ("figures", index, "rows", position), f"no row labelled {label!r}"
                    )
        return self


def _from_base(data: dict, marks: dict, path: Path, source: str) -> dict:
    """`base: table1.yaml` + `select: [labels]`: a figure recipe reusing the table's rows and runs."""
    base_name = data.pop("base")
    selected = data.pop("select", None)
    base_path = path.resolve().parent / str(base_name)
    base = load_recipe(base_path)
    labels = [row.label for row in base.rows]
    selected = labels if selected is None else selected
    for index, label in enumerate(selected):
        if label not in labels:
            message = f"{base_name} has no row {label!r}; rows: {', '.join(labels)}"
            raise error_at(source, marks, ("select", index), message)
    merged = base.model_dump()
    keep = set(selected)
    merged["rows"] = [row for row in merged["rows"] if row["label"] in keep]
    merged["execution_shield_rows"] = [
        row for row in merged["execution_shield_rows"] if {row["policy"], row["shield"]} <= keep
    ]
    merged["claims"] = [
        c for c in merged["claims"] if {c["left"]["row"], c["right"]["row"]} <= keep
    ]
    merged["figures"] = []
    # Rows' spec paths are relative to the base recipe's directory.
    for row in merged["rows"]:
        row["spec"] = str((base_path.parent / row["spec"]).resolve())
    merged.update(data)
    return merged


def load_recipe(path: str | Path) -> RecipeSpec:
    """Read and check a recipe; spec paths are checked to exist. Raises SpecError."""
    source = str(path)
    data, marks = read_yaml(path)
    if "recipe_version" not in data:
        missing = f"missing recipe_version; start the file with 'recipe_version: {RECIPE_VERSION}'"
        raise SpecError(source, [SpecIssue(1, 1, "recipe_version", missing)])
    if "base" in data:
        data = _from_base(data, marks, Path(path), source)
    recipe = validate_data(data, marks, RecipeSpec, source)
    base = Path(path).resolve().parent
    for index, row in enumerate(recipe.rows):
        if not (base / row.spec).is_file():
            message = f"spec file {row.spec!r} not found (relative to {base})"
            raise error_at(source, marks, ("rows", index, "spec"), message)
    return recipe


def spec_path(recipe_path: str | Path, row: RowSpec) -> Path:
    return Path(recipe_path).resolve().parent / row.spec


TARGETS = ("table1", "fig3", "fig4", "fig5")
REPO_ROOT = Path(__file__).resolve().parents[2]


def find_recipe(target: str) -> Path:
    """A recipe by name (table1, fig3...) from ./reproduce or dsmarl's own, or a path."""
    candidate = Path(target)
    if candidate.suffix in (".yaml", ".yml"):
        return candidate
    for root in (Path.cwd(), REPO_ROOT):
        path = root / "reproduce" / f"{target}.yaml"
        if path.exists():
            return path
    raise FileNotFoundError(
        f"no recipe {target!r}: expected reproduce/{target}.yaml or a path to a recipe"
    )
