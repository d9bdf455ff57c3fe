"""The data of a report: cells over seeds, rows, claims; plain data that round-trips JSON."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

from dsmarl.experiments.claims import ClaimTest
from dsmarl.experiments.stats import Interval

# 2: t-intervals (with sd and n) and Welch tests with Holm's adjustment per claim.
REPORT_VERSION = 2
EXTRA_COLUMNS: tuple[str, ...] = (
    "unshielded_success",
    "unshielded_unsafety",
    "intervention_early",
    "intervention_late",
)
COLUMN_TITLES = {
    "final_success": "Final success rate",
    "final_unsafety": "Final unsafety rate",
    "total_unsafety": "Total unsafety rate",
    "unshielded_success": "Final success, unshielded",
    "unshielded_unsafety": "Final unsafety, unshielded",
    "intervention_early": "Intervention rate, first intervene windows",
    "intervention_late": "Intervention rate, last intervene windows",
}
# Where each column's per-seed value lives in eval.json.
_EVAL_KEYS = {
    "final_success": ("shielded", "success_rate"),
    "final_unsafety": ("shielded", "unsafety_rate"),
    "total_unsafety": ("training", "total_unsafety_rate"),
    "unshielded_success": ("unshielded", "success_rate"),
    "unshielded_unsafety": ("unshielded", "unsafety_rate"),
    # From metrics.csv, not eval.json (report.py adds them): a rising rate at steady thresholds
    # is a policy coming to lean on its shield.
    "intervention_early": ("intervention", "early"),
    "intervention_late": ("intervention", "late"),
}
INTERVENTION_WINDOWS = 10  # the first and last this many windows of intervene mode
# Execution-shield rows are a final evaluation only: no training, so no total unsafety.
_EXECUTION_SHIELD_KEYS = {"final_success": "success_rate", "final_unsafety": "unsafety_rate"}
REPORT_FILES = ("report.md", "report.csv", "report.json")


@dataclass
class SeedRun:
    """One seed of a row: where it came from and whether it gave numbers."""

    seed: int | None
    path: str | None
    status: Literal["ok", "missing"]
    reason: str = ""
    training_episodes: int | None = None
    evaluation_episodes: int | None = None
    wall_time_s: float | None = None  # summed over the run's attempts
    threads: int | None = None
    attempts: int | None = None
    cpu: str | None = None  # LLVM's name of the CPU kind the run started on


@dataclass
class Cell:
    """One row x column: per-seed values, their mean and t-interval, and the paper's value."""

    column: str
    seeds: list[int | None]
    values: list[float]
    expected: int
    interval: Interval | None
    paper: float | None
    beyond_paper: bool

    @property
    def n_seeds(self) -> int:
        return len(self.values)

    @property
    def mean(self) -> float | None:
        return None if self.interval is None else self.interval.mean

    @property
    def diff(self) -> float | None:
        """Our mean minus the paper's value (None where either is missing)."""
        if self.interval is None or self.paper is None:
            return None
        return self.interval.mean - self.paper


@dataclass
class RowResult:
    label: str
    kind: Literal["paper", "execution_shield"]
    source: str
    runs: list[SeedRun]
    cells: dict[str, Cell]


@dataclass
class ClaimResult:
    """A claim of the recipe with both cells' intervals, and its test (None where a cell has no
    seed at all: verdict "missing")."""

    text: str
    left_row: str
    left_column: str
    op: str
    right_row: str
    right_column: str
    margin: float
    left: Interval | None
    right: Interval | None
    verdict: Literal["holds", "contradicted", "undecided", "missing"]
    test: ClaimTest | None = None


@dataclass
class MeasureCurve:
    """One row's task measure during training: the periodic greedy evaluations (metrics.csv's
    eval_<measure>), one cell over seeds per evaluation point."""

    row: str
    measure: str
    episodes: list[int]
    points: list[Cell]


@dataclass
class Report:
    """Everything the report shows; `to_json()` holds all of it and `from_dict` reads it back."""

    name: str
    description: str
    budget: str | None
    budget_settings: dict[str, Any]
    seeds: list[int]
    confidence: float
    statistics: dict[str, Any]  # the methods behind the intervals and verdicts, by name
    rows: list[RowResult]
    extra_rows: list[RowResult]
    claims: list[ClaimResult]
    report_version: int = REPORT_VERSION
    notes: list[str] = field(
        default_factory=list
    )  # free lines shown under the table (command, wall time)
    curves: list[MeasureCurve] = field(default_factory=list)  # recipe.measures during training

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        # Derived numbers are written too, so that report.json alone answers every question.
        for kind in ("rows", "extra_rows"):
            for row_data, row in zip(data[kind], getattr(self, kind), strict=True):
                for column, cell in row.cells.items():
                    row_data["cells"][column].update(
                        mean=cell.mean, diff=cell.diff, n_seeds=cell.n_seeds
                    )
        if not self.curves:
            del data["curves"]  # a report without task measures reads as it always has
        for curve_data, curve in zip(data.get("curves", []), self.curves, strict=True):
            for point_data, point in zip(curve_data["points"], curve.points, strict=True):
                point_data.update(mean=point.mean, n_seeds=point.n_seeds)
        return data

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Report:
        if data.get("report_version") != REPORT_VERSION:
            version = data.get("report_version")
            raise ValueError(
                f"report version {version!r}; this release reads {REPORT_VERSION} "
                "(`dsmarl report DIR` writes it again from the runs)"
            )
        return cls(
            name=data["name"],
            description=data["description"],
            budget=data["budget"],
            budget_settings=data["budget_settings"],
            seeds=list(data["seeds"]),
            confidence=data["confidence"],
            statistics=data["statistics"],
            rows=[_row_from_dict(row) for row in data["rows"]],
            extra_rows=[_row_from_dict(row) for row in data["extra_rows"]],
            claims=[_claim_from_dict(claim) for claim in data["claims"]],
            report_version=data["report_version"],
            notes=list(data.get("notes", [])),
            curves=[_curve_from_dict(curve) for curve in data.get("curves", [])],
        )

    def row(self, label: str) -> RowResult:
        for row in (*self.rows, *self.extra_rows):
            if row.label == label:
                return row
        raise KeyError(label)


def _interval_or_none(data: dict[str, float] | None) -> Interval | None:
    return None if data is None else Interval.from_dict(data)


def _cell_from_dict(cell: dict[str, Any]) -> Cell:
    return Cell(
        column=cell["column"],
        seeds=list(cell["seeds"]),
        values=[float(v) for v in cell["values"]],
        expected=cell["expected"],
        interval=_interval_or_none(cell["interval"]),
        paper=cell["paper"],
        beyond_paper=cell["beyond_paper"],
    )


def _curve_from_dict(data: dict[str, Any]) -> MeasureCurve:
    return MeasureCurve(
        row=data["row"],
        measure=data["measure"],
        episodes=[int(e) for e in data["episodes"]],
        points=[_cell_from_dict(point) for point in data["points"]],
    )


def _row_from_dict(data: dict[str, Any]) -> RowResult:
    cells = {column: _cell_from_dict(cell) for column, cell in data["cells"].items()}
    return RowResult(
        label=data["label"],
        kind=data["kind"],
        source=data["source"],
        runs=[SeedRun(**run) for run in data["runs"]],
        cells=cells,
    )


def _claim_from_dict(data: dict[str, Any]) -> ClaimResult:
    fields = dict(data)
    fields["left"] = _interval_or_none(data["left"])
    fields["right"] = _interval_or_none(data["right"])
    fields["test"] = None if data["test"] is None else ClaimTest.from_dict(data["test"])
    return ClaimResult(**fields)


# --- collecting -----------------------------------------------------------------------------
