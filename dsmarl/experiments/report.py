"""A recipe's report: our numbers over seeds beside the paper's, and the paper's claims checked.

    report = collect(recipe, runs={"MADDPG": [run_s0, run_s1, run_s2], ...},
                     execution_shield={"MADDPG + execution shield": [shielded_s0, ...]},
                     budget="quick")
    render_report(report, Console())          # rich tables on the terminal
    write_report(report, "runs/quick/table1")  # report.md, report.csv, report.json
    load_report("runs/quick/table1")           # the Report back, for `dsmarl report`

Every cell is the mean over seeds with a 95% percentile-bootstrap interval (dsmarl.experiments.
stats). A seed whose run failed or is unfinished is listed as missing, and the cell is computed
from the seeds that remain (shown as e.g. "2/3 seeds"); a cell with no seed at all is "missing",
and so is the verdict of a claim that needs it.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Literal

from rich.console import Console
from rich.table import Table
from rich.text import Text

from dsmarl.experiments.recipe import COLUMNS, RecipeSpec
from dsmarl.experiments.stats import Interval, bootstrap_ci, claim_verdict
from dsmarl.training.files import atomic_write_text

REPORT_VERSION = 1
EXTRA_COLUMNS: tuple[str, ...] = ("unshielded_success", "unshielded_unsafety")
COLUMN_TITLES = {
    "final_success": "Final success rate",
    "final_unsafety": "Final unsafety rate",
    "total_unsafety": "Total unsafety rate",
    "unshielded_success": "Final success, unshielded",
    "unshielded_unsafety": "Final unsafety, unshielded",
}
# Where each column's per-seed value lives in eval.json.
_EVAL_KEYS = {
    "final_success": ("shielded", "success_rate"),
    "final_unsafety": ("shielded", "unsafety_rate"),
    "total_unsafety": ("training", "total_unsafety_rate"),
    "unshielded_success": ("unshielded", "success_rate"),
    "unshielded_unsafety": ("unshielded", "unsafety_rate"),
}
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


@dataclass
class Cell:
    """One row x column: per-seed values, their mean and interval, and the paper's value."""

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
    text: str
    left_row: str
    left_column: str
    op: str
    right_row: str
    right_column: str
    margin: float
    left: Interval | None
    right: Interval | None
    verdict: Literal["holds", "fails", "undecided", "missing"]


@dataclass
class Report:
    """Everything the report shows; `to_json()` holds all of it and `from_dict` reads it back."""

    name: str
    description: str
    budget: str | None
    budget_settings: dict[str, Any]
    seeds: list[int]
    confidence: float
    bootstrap: dict[str, Any]
    rows: list[RowResult]
    extra_rows: list[RowResult]
    claims: list[ClaimResult]
    created: str = ""
    report_version: int = REPORT_VERSION
    notes: list[str] = field(
        default_factory=list
    )  # free lines shown under the table (command, wall time)

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        # Derived numbers are written too, so that report.json alone answers every question.
        for kind in ("rows", "extra_rows"):
            for row_data, row in zip(data[kind], getattr(self, kind), strict=True):
                for column, cell in row.cells.items():
                    row_data["cells"][column].update(
                        mean=cell.mean, diff=cell.diff, n_seeds=cell.n_seeds
                    )
        return data

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Report:
        if data.get("report_version") != REPORT_VERSION:
            version = data.get("report_version")
            raise ValueError(f"report version {version!r}; this release reads {REPORT_VERSION}")
        return cls(
            name=data["name"],
            description=data["description"],
            budget=data["budget"],
            budget_settings=data["budget_settings"],
            seeds=list(data["seeds"]),
            confidence=data["confidence"],
            bootstrap=data["bootstrap"],
            rows=[_row_from_dict(row) for row in data["rows"]],
            extra_rows=[_row_from_dict(row) for row in data["extra_rows"]],
            claims=[_claim_from_dict(claim) for claim in data["claims"]],
            created=data.get("created", ""),
            report_version=data["report_version"],
            notes=list(data.get("notes", [])),
        )

    def row(self, label: str) -> RowResult:
        for row in (*self.rows, *self.extra_rows):
            if row.label == label:
                return row
        raise KeyError(label)


def _interval_or_none(data: dict[str, float] | None) -> Interval | None:
    return None if data is None else Interval.from_dict(data)


def _row_from_dict(data: dict[str, Any]) -> RowResult:
    cells = {}
    for column, cell in data["cells"].items():
        cells[column] = Cell(
            column=cell["column"],
            seeds=list(cell["seeds"]),
            values=[float(v) for v in cell["values"]],
            expected=cell["expected"],
            interval=_interval_or_none(cell["interval"]),
            paper=cell["paper"],
            beyond_paper=cell["beyond_paper"],
        )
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
    return ClaimResult(**fields)


# --- collecting -----------------------------------------------------------------------------


def _read_json(path: Path) -> Any:
    with open(path) as file:
        return json.load(file)


def _read_run(path: Path) -> tuple[SeedRun, dict[str, Any] | None]:
    """Read a run directory's eval.json; a missing, failed or unfinished run is not an error."""
    path = Path(path)
    seed = None
    manifest_path = path / "manifest.json"
    manifest: dict[str, Any] = {}
    if manifest_path.exists():
        try:
            manifest = _read_json(manifest_path)
            seed = manifest.get("seed")
        except (OSError, ValueError) as error:
            return SeedRun(None, str(path), "missing", f"unreadable manifest.json: {error}"), None
    if not path.is_dir():
        return SeedRun(None, str(path), "missing", "no run directory"), None
    status = manifest.get("status")
    if status not in (None, "finished"):
        reason = f"run {status}"
        if manifest.get("error"):
            reason += f": {str(manifest['error']).splitlines()[0]}"
        return SeedRun(seed, str(path), "missing", reason), None
    eval_path = path / "eval.json"
    if not eval_path.exists():
        return SeedRun(seed, str(path), "missing", "no eval.json (run unfinished?)"), None
    try:
        result = _read_json(eval_path)
    except (OSError, ValueError) as error:
        return SeedRun(seed, str(path), "missing", f"unreadable eval.json: {error}"), None
    run = SeedRun(
        seed,
        str(path),
        "ok",
        training_episodes=result.get("training", {}).get("episodes"),
        evaluation_episodes=result.get("shielded", {}).get("episodes"),
    )
    return run, result


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(value) else None


def _cell(
    column: str,
    seeds: Sequence[int | None],
    values: Sequence[float | None],
    paper: float | None,
    beyond_paper: bool,
    bootstrap: dict[str, Any],
    confidence: float,
) -> Cell:
    kept = [(seed, value) for seed, value in zip(seeds, values, strict=True) if value is not None]
    numbers = [value for _, value in kept]
    interval = (
        bootstrap_ci(
            numbers, confidence, seed=bootstrap["seed"], n_resamples=bootstrap["n_resamples"]
        )
        if numbers
        else None
    )
    return Cell(
        column, [seed for seed, _ in kept], numbers, len(values), interval, paper, beyond_paper
    )


def _paper_row(
    recipe: RecipeSpec,
    index: int,
    paths: Sequence[Path],
    default_seeds: Sequence[int],
    bootstrap: dict[str, Any],
    confidence: float,
) -> RowResult:
    spec_row = recipe.rows[index]
    runs: list[SeedRun] = []
    results: list[dict[str, Any] | None] = []
    for position, path in enumerate(paths):
        run, result = _read_run(path)
        if run.seed is None and len(paths) == len(default_seeds):
            run.seed = default_seeds[position]  # paths are given in seed order
        runs.append(run)
        results.append(result)
    if not paths:  # the row was not run at all: every seed is missing
        runs = [SeedRun(seed, None, "missing", "not run") for seed in default_seeds]
        results = [None] * len(default_seeds)
    seeds = [run.seed for run in runs]
    cells = {}
    for column in (*COLUMNS, *EXTRA_COLUMNS):
        part, key = _EVAL_KEYS[column]
        values = [None if r is None else _number(r.get(part, {}).get(key)) for r in results]
        paper = getattr(spec_row.paper, column) if column in COLUMNS else None
        cells[column] = _cell(
            column, seeds, values, paper, column not in COLUMNS, bootstrap, confidence
        )
    return RowResult(spec_row.label, "paper", spec_row.spec, runs, cells)


def _execution_shield_row(
    label: str,
    source: str,
    results: Sequence[dict[str, Any] | None],
    default_seeds: Sequence[int],
    bootstrap: dict[str, Any],
    confidence: float,
) -> RowResult:
    runs = []
    seeds: list[int | None] = []
    kept: list[dict[str, Any] | None] = []
    if not results:
        results = [None] * len(default_seeds)
    for index, result in enumerate(results):
        fallback = default_seeds[index] if len(results) == len(default_seeds) else None
        seed = result.get("seed", fallback) if isinstance(result, dict) else fallback
        seeds.append(seed)
        if not isinstance(result, dict) or result.get("error"):
            reason = result.get("error") if isinstance(result, dict) else "no evaluation"
            runs.append(SeedRun(seed, None, "missing", str(reason)))
            kept.append(None)
        else:
            path = result.get("path", result.get("run"))
            runs.append(SeedRun(seed, path, "ok", evaluation_episodes=result.get("episodes")))
            kept.append(result)
    cells = {}
    for column, key in _EXECUTION_SHIELD_KEYS.items():
        values = [None if r is None else _number(r.get(key)) for r in kept]
        cells[column] = _cell(column, seeds, values, None, True, bootstrap, confidence)
    return RowResult(label, "execution_shield", source, runs, cells)


def collect(
    recipe: RecipeSpec,
    runs: dict[str, list[Path]],
    execution_shield: dict[str, list[dict[str, Any] | None]] | None = None,
    *,
    budget: str | None = None,
    seeds: Sequence[int] | None = None,
    confidence: float = 0.95,
    bootstrap_seed: int = 0,
    n_resamples: int = 10_000,
) -> Report:
    """Build the report of `recipe` from its run directories.

    runs: row label -> that row's run directories, one per seed (a directory that does not exist,
    or whose run failed or is unfinished, is reported as a missing seed). execution_shield: extra
    row label -> one dict per seed with the keys of eval.json's "shielded" part (optionally
    "seed", and "path" or "run"; None, or a dict with "error", is a missing seed: pass one rather
    than leaving the seed out, so that it is counted). budget: the budget's name, shown with its
    settings from the recipe.
    """
    execution_shield = execution_shield or {}
    bootstrap = {"method": "percentile", "n_resamples": n_resamples, "seed": bootstrap_seed}
    seed_list = list(recipe.seeds if seeds is None else seeds)
    rows = [
        _paper_row(recipe, index, runs.get(row.label, []), seed_list, bootstrap, confidence)
        for index, row in enumerate(recipe.rows)
    ]
    extra_specs = {extra.label: extra for extra in recipe.execution_shield_rows}
    extra_labels = [
        *extra_specs,
        *(label for label in execution_shield if label not in extra_specs),
    ]
    extra_rows = []
    for label in extra_labels:
        extra = extra_specs.get(label)
        source = (
            f"{extra.policy} policies under the final {extra.shield} shield of the same seed"
            if extra
            else "execution shield"
        )
        extra_rows.append(
            _execution_shield_row(
                label, source, execution_shield.get(label, []), seed_list, bootstrap, confidence
            )
        )
    by_label = {row.label: row for row in rows}
    claims = []
    for claim in recipe.claims:
        left = by_label[claim.left.row].cells[claim.left.column].interval
        right = by_label[claim.right.row].cells[claim.right.column].interval
        verdict = (
            "missing"
            if left is None or right is None
            else claim_verdict(left, right, claim.op, claim.margin)
        )
        claims.append(
            ClaimResult(
                claim.text,
                claim.left.row,
                claim.left.column,
                claim.op,
                claim.right.row,
                claim.right.column,
                claim.margin,
                left,
                right,
                verdict,
            )
        )
    budget_settings = recipe.budgets[budget].model_dump() if budget in recipe.budgets else {}
    return Report(
        name=recipe.name,
        description=recipe.description,
        budget=budget,
        budget_settings=budget_settings,
        seeds=seed_list,
        confidence=confidence,
        bootstrap=bootstrap,
        rows=rows,
        extra_rows=extra_rows,
        claims=claims,
        created=datetime.now(timezone.utc).isoformat(timespec="seconds"),
    )


# --- formatting -----------------------------------------------------------------------------


def _fmt(value: float | None, signed: bool = False) -> str:
    if value is None:
        return "–"
    return f"{value:+.3f}" if signed else f"{value:.3f}"


def format_interval(interval: Interval | None) -> str:
    """'0.812 [0.700, 0.900]', or 'missing'."""
    if interval is None:
        return "missing"
    return f"{interval.mean:.3f} [{interval.low:.3f}, {interval.high:.3f}]"


def _ok_runs(row: RowResult) -> int:
    return sum(run.status == "ok" for run in row.runs)


def _seed_note(cell: Cell, row: RowResult) -> str:
    """A note only where a cell has fewer seeds than its row (whose seeds column says the rest)."""
    return "" if cell.n_seeds in (0, _ok_runs(row)) else f" ({cell.n_seeds} seeds)"


def _row_seeds(row: RowResult) -> str:
    return f"{_ok_runs(row)}/{len(row.runs)}"


def _budget_line(report: Report) -> str:
    parts = []
    if report.budget:
        settings = ", ".join(
            f"{key} {value}"
            for key, value in report.budget_settings.items()
            if value not in (None, "") and key != "description"
        )
        parts.append(f"budget `{report.budget}`" + (f" ({settings})" if settings else ""))
    parts.append("seeds " + ", ".join(str(seed) for seed in report.seeds))
    episodes = sorted(
        {run.training_episodes for row in report.rows for run in row.runs if run.training_episodes}
    )
    if episodes:
        parts.append("training episodes per run " + ", ".join(f"{e:,}" for e in episodes))
    evaluation = sorted(
        {
            run.evaluation_episodes
            for row in report.rows
            for run in row.runs
            if run.evaluation_episodes
        }
    )
    if evaluation:
        parts.append("final evaluation " + ", ".join(f"{e:,}" for e in evaluation) + " episodes")
    return "; ".join(parts)


def _method_line(report: Report) -> str:
    level = f"{report.confidence:.0%}"
    return (
        f"Each cell: mean over seeds [{level} {report.bootstrap['method']} bootstrap interval, "
        f"{report.bootstrap['n_resamples']:,} resamples, seed {report.bootstrap['seed']}]; "
        "one seed or equal seeds give a degenerate interval [v, v]."
    )


VERDICT_RULE = (
    "A claim 'A > B' holds when the lower end of A's interval exceeds the upper end of B's by more "
    "than the claim's margin, fails when even A's upper end minus B's lower end does not exceed "
    "the margin, and is undecided otherwise ('<' mirrored)."
)
_VERDICT_STYLES = {
    "holds": "bold green",
    "fails": "bold red",
    "undecided": "yellow",
    "missing": "dim",
}


def _missing_runs(report: Report) -> list[str]:
    lines = []
    for row in (*report.rows, *report.extra_rows):
        for run in row.runs:
            if run.status != "ok":
                where = f" ({run.path})" if run.path else ""
                lines.append(f"{row.label}, seed {run.seed}{where}: {run.reason}")
    return lines


_EXTRA_TITLES = (
    "success, shielded",
    "unsafety, shielded",
    "success, unshielded",
    "unsafety, unshielded",
)


def _extra_cells(row: RowResult) -> list[str]:
    cells = [row.cells.get(c) for c in ("final_success", "final_unsafety", *EXTRA_COLUMNS)]
    return ["n/a" if c is None else format_interval(c.interval) + _seed_note(c, row) for c in cells]


# --- terminal -------------------------------------------------------------------------------


def _rich_cell(cell: Cell, row: RowResult) -> Text:
    text = Text(format_interval(cell.interval) + _seed_note(cell, row))
    if cell.paper is not None:
        text.append(f"\n(paper {cell.paper:.3f}", style="cyan")
        if cell.diff is not None:
            text.append(f", {cell.diff:+.3f}", style="cyan")
        text.append(")", style="cyan")
    return text


def render_report(report: Report, console: Console) -> None:
    """Print the report: Table I with the paper beside each cell, the extra table, the claims."""
    main = Table(title=f"{report.name}: ours vs the paper", title_justify="left", show_lines=True)
    main.add_column("Algorithm", style="bold")
    for column in COLUMNS:
        main.add_column(COLUMN_TITLES[column])
    main.add_column("seeds", justify="right")
    for row in report.rows:
        main.add_row(row.label, *(_rich_cell(row.cells[c], row) for c in COLUMNS), _row_seeds(row))
    console.print(main)
    console.print(Text(_budget_line(report).replace("`", ""), style="dim"))
    console.print(Text(_method_line(report), style="dim"))
    for note in report.notes:
        console.print(Text(note, style="dim"))

    extra = Table(
        title="Beyond the paper: shielded and unshielded final policies", title_justify="left"
    )
    extra.add_column("Algorithm", style="bold")
    for title in _EXTRA_TITLES:
        extra.add_column(title)
    extra.add_column("seeds", justify="right")
    for row in (*report.rows, *report.extra_rows):
        extra.add_row(row.label, *_extra_cells(row), _row_seeds(row))
    console.print(extra)

    if report.claims:
        claims = Table(title="Claims of the paper", title_justify="left")
        claims.add_column("#", justify="right")
        claims.add_column("claim")
        claims.add_column("left")
        claims.add_column("right")
        claims.add_column("verdict")
        for number, claim in enumerate(report.claims, 1):
            claims.add_row(
                str(number), claim.text, format_interval(claim.left), format_interval(claim.right),
                Text(claim.verdict, style=_VERDICT_STYLES[claim.verdict]),
            )  # fmt: skip
        console.print(claims)
        console.print(Text(VERDICT_RULE, style="dim"))
    for line in _missing_runs(report):
        console.print(Text(f"missing: {line}", style="red"))


# --- files ----------------------------------------------------------------------------------


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|")


def report_markdown(report: Report) -> str:
    """The report as Markdown that reads well in a GitHub README."""
    out = [f"## {report.name}: ours vs the paper", ""]
    if report.description:
        out += [_md_escape(report.description), ""]
    header = ["Algorithm"]
    for column in COLUMNS:
        header += [COLUMN_TITLES[column], "paper (ours − paper)"]
    header.append("seeds")
    out += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in report.rows:
        cells = [_md_escape(row.label)]
        for column in COLUMNS:
            cell = row.cells[column]
            cells.append(format_interval(cell.interval) + _seed_note(cell, row))
            paper = _fmt(cell.paper)
            cells.append(paper if cell.diff is None else f"{paper} ({cell.diff:+.3f})")
        cells.append(_row_seeds(row))
        out.append("| " + " | ".join(cells) + " |")
    out += ["", _budget_line(report) + ".", "", _method_line(report), ""]
    out += [*(f"{_md_escape(note)}\n" for note in report.notes)]

    out += [
        "### Beyond the paper (not in the paper's Table I)",
        "",
        "Every policy's final rates with its own execution-time shield and without any shield, "
        "and the plain-trained policies evaluated under the DS variant's final shield of the "
        "same seed.",
        "",
        "| Algorithm | " + " | ".join(_EXTRA_TITLES) + " | seeds |",
        "|---|---|---|---|---|---|",
    ]
    for row in (*report.rows, *report.extra_rows):
        out.append(
            f"| {_md_escape(row.label)} | "
            + " | ".join(_extra_cells(row))
            + f" | {_row_seeds(row)} |"
        )
    out.append("")

    if report.claims:
        out += [
            "### Claims of the paper",
            "",
            "| # | Claim | left | right | verdict |",
            "|---|---|---|---|---|",
        ]
        for number, claim in enumerate(report.claims, 1):
            verdict = (
                f"**{claim.verdict}**" if claim.verdict in ("holds", "fails") else claim.verdict
            )
            out.append(
                f"| {number} | {_md_escape(claim.text)} | {format_interval(claim.left)} | "
                f"{format_interval(claim.right)} | {verdict} |"
            )
        counts = {
            v: sum(c.verdict == v for c in report.claims)
            for v in ("holds", "fails", "undecided", "missing")
        }
        summary = ", ".join(f"{n} {v}" for v, n in counts.items() if n)
        out += ["", f"{summary}. {VERDICT_RULE}", ""]

    missing = _missing_runs(report)
    if missing:
        out += ["### Missing runs", "", *(f"- {_md_escape(line)}" for line in missing), ""]
    return "\n".join(out)


CSV_COLUMNS = ("row", "column", "mean", "low", "high", "n_seeds", "paper", "diff", "beyond_paper")


def report_csv(report: Report) -> str:
    """One line per row x column."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for row in (*report.rows, *report.extra_rows):
        for column, cell in row.cells.items():
            interval = cell.interval
            writer.writerow([
                row.label, column,
                "" if interval is None else repr(interval.mean),
                "" if interval is None else repr(interval.low),
                "" if interval is None else repr(interval.high),
                cell.n_seeds,
                "" if cell.paper is None else repr(cell.paper),
                "" if cell.diff is None else repr(cell.diff),
                str(cell.beyond_paper).lower(),
            ])  # fmt: skip
    return buffer.getvalue()


def write_report(report: Report, out_dir: str | Path) -> list[Path]:
    """Write report.md, report.csv and report.json into `out_dir`; return their paths."""
    out_dir = Path(out_dir)
    texts = {
        "report.md": report_markdown(report),
        "report.csv": report_csv(report),
        "report.json": report.to_json(),
    }
    paths = []
    for name, text in texts.items():
        atomic_write_text(out_dir / name, text)
        paths.append(out_dir / name)
    return paths


def load_report(path: str | Path) -> Report:
    """Read a report back from its directory (or its report.json)."""
    path = Path(path)
    if path.is_dir():
        path = path / "report.json"
    return Report.from_dict(_read_json(path))
