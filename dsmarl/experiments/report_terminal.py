"""A report on the terminal: rich tables of Table I with the paper beside each cell, the
policies with and without their shield, and the claims (the Markdown: report_format.py)."""

from __future__ import annotations

from rich.console import Console
from rich.table import Table
from rich.text import Text

from dsmarl.experiments.recipe import COLUMNS
from dsmarl.experiments.report_format import (
    EXTRA_TITLES,
    VERDICT_RULE,
    VERDICT_STYLES,
    budget_line,
    claim_cells,
    claim_summary,
    extra_cells,
    format_interval,
    has_paper_values,
    method_line,
    missing_runs,
    row_seeds,
    seed_note,
    untested_claims,
)
from dsmarl.experiments.report_model import COLUMN_TITLES, Cell, Report, RowResult


def _rich_cell(cell: Cell, row: RowResult) -> Text:
    text = Text(format_interval(cell.interval) + seed_note(cell, row))
    if cell.paper is not None:
        text.append(f"\n(paper {cell.paper:.3f}", style="cyan")
        if cell.diff is not None:
            text.append(f", {cell.diff:+.3f}", style="cyan")
        text.append(")", style="cyan")
    return text


def _rich_claims(report: Report) -> Table:
    """The Markdown's claims table, narrower: a claim's cells under its text, short headers."""
    table = Table(title="Claims of the paper", title_justify="left", show_lines=True)
    table.add_column("#", justify="right")
    table.add_column("claim\nleft vs right", ratio=1)
    for title in ("difference\n[95% Welch]", "adj.\np", "P(impr.)", "verdict", "seeds\nneeded"):
        table.add_column(title, no_wrap=True)
    for number, claim in enumerate(report.claims, 1):
        text = Text(claim.text)
        text.append(f"\n{format_interval(claim.left)} vs {format_interval(claim.right)}", "dim")
        difference, p_adjusted, improvement, needed = claim_cells(claim)
        table.add_row(
            str(number), text, Text(difference.replace(" [", "\n[")), p_adjusted, improvement,
            Text(claim.verdict, style=VERDICT_STYLES[claim.verdict]), needed,
        )  # fmt: skip
    return table


def render_report(report: Report, console: Console) -> None:
    """Print the report: Table I with the paper beside each cell, the extra table, the claims."""
    title = f"{report.name}: ours vs the paper" if has_paper_values(report) else report.name
    main = Table(title=title, title_justify="left", show_lines=True)
    main.add_column("Algorithm", style="bold")
    for column in COLUMNS:
        main.add_column(COLUMN_TITLES[column])
    main.add_column("seeds", justify="right")
    for row in report.rows:
        main.add_row(row.label, *(_rich_cell(row.cells[c], row) for c in COLUMNS), row_seeds(row))
    console.print(main)
    console.print(Text(budget_line(report).replace("`", ""), style="dim"))
    console.print(Text(method_line(report), style="dim"))
    for note in report.notes:
        console.print(Text(note, style="dim"))

    extra = Table(
        title="Beyond the paper: shielded and unshielded final policies", title_justify="left"
    )
    extra.add_column("Algorithm", style="bold")
    for title in EXTRA_TITLES:
        extra.add_column(title)
    extra.add_column("seeds", justify="right")
    for row in (*report.rows, *report.extra_rows):
        extra.add_row(row.label, *extra_cells(row), row_seeds(row))
    console.print(extra)

    if report.claims:
        console.print(_rich_claims(report))
        for line in (claim_summary(report), *untested_claims(report)):
            console.print(Text(line))
        console.print(Text(VERDICT_RULE.replace("**", ""), style="dim"))
    for line in missing_runs(report):
        console.print(Text(f"missing: {line}", style="red"))
