"""A report rendered: rich tables on the terminal, Markdown for a README, CSV."""

from __future__ import annotations

import csv
import io

from rich.console import Console
from rich.table import Table
from rich.text import Text

from dsmarl.experiments.recipe import COLUMNS
from dsmarl.experiments.report_model import (
    COLUMN_TITLES,
    EXTRA_COLUMNS,
    Cell,
    Report,
    RowResult,
)
from dsmarl.experiments.stats import Interval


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


# Budget fields that do not change a number of the report.
_NOT_SETTINGS = ("description", "keep_final_checkpoint")


def _budget_line(report: Report) -> str:
    parts = []
    if report.budget:
        settings = ", ".join(
            f"{key} {value}"
            for key, value in report.budget_settings.items()
            if value not in (None, "") and key not in _NOT_SETTINGS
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


def _beyond_paper_section(report: Report) -> list[str]:
    out = [
        "### Beyond the paper (not in the paper's Table I)",
        "",
        "Every policy's final rates with its own execution-time shield and without any shield, "
        "and the plain-trained policies evaluated under the DS variant's final shield of the "
        "same seed. Intervention: the mean rate over the first and the last 10 windows of "
        "intervene-mode training (a rate that rises at steady thresholds is a policy coming to "
        "lean on its shield).",
        "",
        "| Algorithm | " + " | ".join(_EXTRA_TITLES) + " | seeds |",
        "|" + "---|" * (len(_EXTRA_TITLES) + 2),
    ]
    for row in (*report.rows, *report.extra_rows):
        out.append(
            f"| {_md_escape(row.label)} | "
            + " | ".join(_extra_cells(row))
            + f" | {_row_seeds(row)} |"
        )
    return [*out, ""]


def _claims_section(report: Report) -> list[str]:
    if not report.claims:
        return []
    out = [
        "### Claims of the paper",
        "",
        "| # | Claim | left | right | verdict |",
        "|---|---|---|---|---|",
    ]
    for number, claim in enumerate(report.claims, 1):
        verdict = f"**{claim.verdict}**" if claim.verdict in ("holds", "fails") else claim.verdict
        out.append(
            f"| {number} | {_md_escape(claim.text)} | {format_interval(claim.left)} | "
            f"{format_interval(claim.right)} | {verdict} |"
        )
    verdicts = ("holds", "fails", "undecided", "missing")
    counts = {v: sum(c.verdict == v for c in report.claims) for v in verdicts}
    summary = ", ".join(f"{n} {v}" for v, n in counts.items() if n)
    return [*out, "", f"{summary}. {VERDICT_RULE}", ""]


def _precision_section(report: Report) -> list[str]:
    """The shield's precision per category: of its unsafe verdicts, the share that would crash."""
    rows = [row for row in report.rows if any(c.startswith("precision_") for c in row.cells)]
    if not rows:
        return []
    names = sorted({c for row in rows for c in row.cells if c.startswith("precision_")})
    out = [
        "### Shield precision",
        "",
        "Of the final shield's unsafe verdicts in the final evaluation, the share whose proposal, "
        "applied, would have crashed into that category's event within the recipe's "
        "`precision_steps` steps (design §12).",
        "",
        "| Algorithm | " + " | ".join(n.removeprefix("precision_") for n in names) + " | seeds |",
        "|" + "---|" * (len(names) + 2),
    ]
    for row in rows:
        cells = [row.cells.get(n) for n in names]
        shown = ["n/a" if c is None else format_interval(c.interval) for c in cells]
        out.append(f"| {_md_escape(row.label)} | " + " | ".join(shown) + f" | {_row_seeds(row)} |")
    return [*out, ""]


def _runs_section(report: Report) -> list[str]:
    """Each finished run's wall time (over its attempts), threads and CPU kind, and the total."""
    runs = [(row.label, run) for row in report.rows for run in row.runs if run.status == "ok"]
    timed = [(label, run) for label, run in runs if run.wall_time_s is not None]
    if not timed:
        return []
    out = [
        "### Runs",
        "",
        "| Algorithm | seed | wall time | threads | attempts | CPU |",
        "|---|---|---|---|---|---|",
    ]
    for label, run in timed:
        out.append(
            f"| {_md_escape(label)} | {run.seed} | {run.wall_time_s / 60:.1f} min | "
            f"{run.threads or '?'} | {run.attempts or '?'} | {run.cpu or '?'} |"
        )
    total = sum(run.wall_time_s for _, run in timed)
    out += [
        "",
        f"{len(timed)} runs, {total / 3600:.2f} h of training in total (summed over runs).",
        "",
    ]
    return out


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
    "intervention, early",
    "intervention, late",
)


def _extra_cells(row: RowResult) -> list[str]:
    cells = [row.cells.get(c) for c in ("final_success", "final_unsafety", *EXTRA_COLUMNS)]
    return [_extra_cell(c, row) for c in cells]


def _extra_cell(cell: Cell | None, row: RowResult) -> str:
    # A finished run without intervene-mode windows has no intervention rate: not missing.
    inapplicable = cell is not None and cell.column.startswith("intervention") and _ok_runs(row)
    if cell is None or (inapplicable and not cell.values):
        return "n/a"
    return format_interval(cell.interval) + _seed_note(cell, row)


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

    out += _beyond_paper_section(report)
    out += _claims_section(report)
    out += _precision_section(report)
    out += _runs_section(report)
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
