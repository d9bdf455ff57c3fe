"""A report rendered as Markdown for a README, and the pieces every rendering shares (the
terminal's rich tables: report_terminal.py; CSV: report_csv.py)."""

from __future__ import annotations

from dsmarl.experiments.recipe import COLUMNS
from dsmarl.experiments.report_model import (
    COLUMN_TITLES,
    EXTRA_COLUMNS,
    Cell,
    ClaimResult,
    Report,
    RowResult,
)
from dsmarl.experiments.stats import Interval


def _fmt(value: float | None, signed: bool = False) -> str:
    if value is None:
        return "–"
    return f"{value:+.3f}" if signed else f"{value:.3f}"


def format_interval(interval: Interval | None) -> str:
    """'0.812 [0.700, 0.900]', '0.812 (n = 1, no interval)', or 'missing'."""
    if interval is None:
        return "missing"
    if interval.low is None or interval.high is None:
        return f"{interval.mean:.3f} (n = 1, no interval)"
    return f"{interval.mean:.3f} [{interval.low:.3f}, {interval.high:.3f}]"


def _ok_runs(row: RowResult) -> int:
    return sum(run.status == "ok" for run in row.runs)


def seed_note(cell: Cell, row: RowResult) -> str:
    """A note only where a cell has fewer seeds than its row (whose seeds column says the rest)."""
    return "" if cell.n_seeds in (0, _ok_runs(row)) else f" ({cell.n_seeds} seeds)"


def row_seeds(row: RowResult) -> str:
    return f"{_ok_runs(row)}/{len(row.runs)}"


# Budget fields that do not change a number of the report.
_NOT_SETTINGS = ("description", "keep_final_checkpoint", "seeds")  # seeds: beside the report's


def budget_line(report: Report) -> str:
    parts = []
    if report.budget:
        settings = ", ".join(
            f"{key} {value}"
            for key, value in report.budget_settings.items()
            if value not in (None, "") and key not in _NOT_SETTINGS
        )
        parts.append(f"budget `{report.budget}`" + (f" ({settings})" if settings else ""))
    seeds = "seeds " + ", ".join(str(seed) for seed in report.seeds)
    planned = report.budget_settings.get("seeds")
    if planned and list(planned) != list(report.seeds):
        seeds += " (the budget's: " + ", ".join(str(seed) for seed in planned) + ")"
    parts.append(seeds)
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


def _seed_counts(report: Report) -> list[int]:
    cells = [c for row in (*report.rows, *report.extra_rows) for c in row.cells.values()]
    return sorted({cell.n_seeds for cell in cells if cell.n_seeds})


def interval_label(report: Report) -> str:
    """'95% t-interval over 5 seeds' (or over 3-5 seeds where cells have different counts)."""
    counts = _seed_counts(report)
    level = f"{report.confidence:.0%}"
    if not counts:
        return f"{level} t-interval over seeds"
    if counts == [1]:
        return f"{level} t-interval over 1 seed"
    seeds = str(counts[0]) if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
    return f"{level} t-interval over {seeds} seeds"


def method_line(report: Report) -> str:
    quantile = f"{(1 + report.confidence) / 2:g}"
    return (
        f"Each cell: mean over seeds [{interval_label(report)}: mean ± t({quantile}, n − 1)·s/√n, "
        "s the SD of the seeds' values; a rate's interval may reach beyond [0, 1]]; a cell with "
        "one seed (n = 1) has no interval."
    )


VERDICT_RULE = (
    "Each claim 'A > B' ('A < B'), with its margin m (0 unless the claim states one), is a "
    "two-sided Welch t-test over the seeds of whether the difference of the means, taken in the "
    "claimed direction, equals m; the p-values of this report's claims are adjusted together by "
    "Holm's method, so that the chance of any wrong 'holds' or 'contradicted' in this report is "
    "at most 5%. A claim **holds** when its adjusted p < 0.05 and the difference lies beyond the "
    "margin in the claimed direction, is **contradicted** when its adjusted p < 0.05 and the "
    "difference falls short of the margin (with no margin: points the other way), and is "
    "**undecided** otherwise, a claim without a test included. Difference: in the claimed "
    "direction (A − B; for '<', B − A), with its 95% Welch interval. P(improvement): the share "
    "of pairs (a seed of A, a seed of B) in which A's value is the better one in the claimed "
    "direction, ties counted half. Seeds needed (undecided claims): seeds per arm for an 80% "
    "chance that the test, at the level the claim's p must beat at its rank under Holm, finds "
    "the difference if the true difference and SDs were those observed; '—' where the observed "
    "difference is not beyond the margin in the claimed direction, or there is no test."
)
VERDICT_STYLES = {
    "holds": "bold green",
    "contradicted": "bold red",
    "undecided": "yellow",
    "missing": "dim",
}
VERDICTS = ("holds", "contradicted", "undecided", "missing")


def _p(value: float | None) -> str:
    if value is None:
        return "–"
    return "< 0.001" if value < 0.001 else f"{value:.3f}"


def claim_cells(claim: ClaimResult) -> list[str]:
    """difference [Welch interval], adjusted p, P(improvement), seeds needed."""
    test = claim.test
    if test is None:
        return ["–", "–", "–", ""]
    difference = f"{test.difference:+.3f}"
    if test.low is not None and test.high is not None:
        difference += f" [{test.low:+.3f}, {test.high:+.3f}]"
    needed = ""
    if test.verdict == "undecided":
        if test.seeds_needed is not None:
            needed = str(test.seeds_needed)
        elif test.seeds_needed_note.startswith("more than"):
            needed = "> " + test.seeds_needed_note.removeprefix("more than ")
        else:
            needed = "—"
    return [difference, _p(test.p_adjusted), f"{test.probability_of_improvement:.2f}", needed]


_CLAIM_HEADER = (
    "#", "Claim", "left", "right", "difference [95% Welch]", "adjusted p", "P(improvement)",
    "verdict", "seeds needed",
)  # fmt: skip


def claim_summary(report: Report) -> str:
    counts = {v: sum(c.verdict == v for c in report.claims) for v in VERDICTS}
    tested = sum(c.test is not None and c.test.p_value is not None for c in report.claims)
    summary = ", ".join(f"{n} {v}" for v, n in counts.items() if n)
    family = f"Holm over the {tested} claims with a test" if tested else "no claim has a test"
    return f"{summary} ({family})."


def untested_claims(report: Report) -> list[str]:
    """Why claims with data have no test (e.g. one seed in an arm), one line per reason."""
    by_reason: dict[str, list[str]] = {}
    for number, claim in enumerate(report.claims, 1):
        if claim.test is not None and claim.test.reason:
            by_reason.setdefault(claim.test.reason, []).append(str(number))
    return [
        f"Claim{'s' if len(numbers) > 1 else ''} {', '.join(numbers)}: {reason}."
        for reason, numbers in by_reason.items()
    ]


def _beyond_paper_section(report: Report) -> list[str]:
    title = "Beyond the paper (not in the paper's Table I)"
    if not has_paper_values(report):
        title = "Shielded and unshielded final policies"
    out = [
        f"### {title}",
        "",
        "Every policy's final rates with its own execution-time shield and without any shield, "
        "and the plain-trained policies evaluated under the DS variant's final shield of the "
        "same seed. Intervention: the mean rate over the first and the last 10 windows of "
        "intervene-mode training (a rate that rises at steady thresholds is a policy coming to "
        "lean on its shield).",
        "",
        "| Algorithm | " + " | ".join(EXTRA_TITLES) + " | seeds |",
        "|" + "---|" * (len(EXTRA_TITLES) + 2),
    ]
    for row in (*report.rows, *report.extra_rows):
        out.append(
            f"| {_md_escape(row.label)} | "
            + " | ".join(extra_cells(row))
            + f" | {row_seeds(row)} |"
        )
    return [*out, ""]


def _claims_section(report: Report) -> list[str]:
    if not report.claims:
        return []
    out = [
        "### Claims of the paper",
        "",
        "| " + " | ".join(_CLAIM_HEADER) + " |",
        "|" + "---|" * len(_CLAIM_HEADER),
    ]
    for number, claim in enumerate(report.claims, 1):
        decided = claim.verdict in ("holds", "contradicted")
        verdict = f"**{claim.verdict}**" if decided else claim.verdict
        difference, p_adjusted, improvement, needed = claim_cells(claim)
        out.append(
            f"| {number} | {_md_escape(claim.text)} | {format_interval(claim.left)} | "
            f"{format_interval(claim.right)} | {difference} | {p_adjusted} | {improvement} | "
            f"{verdict} | {needed} |"
        )
    notes = [claim_summary(report), *untested_claims(report)]
    return [*out, "", " ".join(notes), "", VERDICT_RULE, ""]


def report_measures(report: Report) -> list[str]:
    """The task measures a report's rows carry (recipe.measures), in the recipe's order."""
    from dsmarl.experiments.recipe import COLUMNS
    from dsmarl.experiments.report_model import EXTRA_COLUMNS

    fixed = (*COLUMNS, *EXTRA_COLUMNS)
    names: list[str] = []
    for row in (*report.rows, *report.extra_rows):
        for column in row.cells:
            if column not in fixed and not column.startswith("precision_") and column not in names:
                names.append(column)
    return names


def _measures_section(report: Report) -> list[str]:
    """The task's own measures of every final policy under its own shield (recipe.measures)."""
    names = report_measures(report)
    if not names:
        return []
    out = [
        "### The task's own measures",
        "",
        "Of each final policy under its own execution-time shield (an execution-shield row: "
        "under that shield), over the final evaluation's episodes; mean over seeds with its "
        "t-interval. mean_return: an episode's return per agent (summed over its steps), "
        "averaged over the agents, as PettingZoo's tools report it.",
        "",
        "| Algorithm | " + " | ".join(names) + " | seeds |",
        "|" + "---|" * (len(names) + 2),
    ]
    for row in (*report.rows, *report.extra_rows):
        cells = [row.cells.get(name) for name in names]
        shown = [
            "n/a" if c is None else format_interval(c.interval) + seed_note(c, row) for c in cells
        ]
        out.append(f"| {_md_escape(row.label)} | " + " | ".join(shown) + f" | {row_seeds(row)} |")
    return [*out, ""]


def _curves_section(report: Report) -> list[str]:
    """The task's measures during training, one table per measure (report.curves)."""
    if not report.curves:
        return []
    out = [
        "### The task's measures during training",
        "",
        "The greedy policy under its training-time shield at each periodic evaluation "
        "(metrics.csv's eval_<measure>, over that evaluation's episodes), by episodes trained; "
        "mean over seeds with its t-interval.",
        "",
    ]
    for measure in dict.fromkeys(curve.measure for curve in report.curves):
        curves = [curve for curve in report.curves if curve.measure == measure]
        episodes = sorted({episode for curve in curves for episode in curve.episodes})
        out += [
            f"{measure}:",
            "",
            "| Algorithm | " + " | ".join(f"{episode:,}" for episode in episodes) + " |",
            "|" + "---|" * (len(episodes) + 1),
        ]
        for curve in curves:
            at = dict(zip(curve.episodes, curve.points, strict=True))
            shown = [
                format_interval(at[episode].interval) if episode in at else "n/a"
                for episode in episodes
            ]
            out.append(f"| {_md_escape(curve.row)} | " + " | ".join(shown) + " |")
        out.append("")
    return out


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
        out.append(f"| {_md_escape(row.label)} | " + " | ".join(shown) + f" | {row_seeds(row)} |")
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


def missing_runs(report: Report) -> list[str]:
    lines = []
    for row in (*report.rows, *report.extra_rows):
        for run in row.runs:
            if run.status != "ok":
                where = f" ({run.path})" if run.path else ""
                lines.append(f"{row.label}, seed {run.seed}{where}: {run.reason}")
    return lines


EXTRA_TITLES = (
    "success, shielded",
    "unsafety, shielded",
    "success, unshielded",
    "unsafety, unshielded",
    "intervention, early",
    "intervention, late",
)


def extra_cells(row: RowResult) -> list[str]:
    cells = [row.cells.get(c) for c in ("final_success", "final_unsafety", *EXTRA_COLUMNS)]
    return [_extra_cell(c, row) for c in cells]


def _extra_cell(cell: Cell | None, row: RowResult) -> str:
    # A finished run without intervene-mode windows has no intervention rate: not missing.
    inapplicable = cell is not None and cell.column.startswith("intervention") and _ok_runs(row)
    if cell is None or (inapplicable and not cell.values):
        return "n/a"
    return format_interval(cell.interval) + seed_note(cell, row)


# --- files ----------------------------------------------------------------------------------


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|")


def has_paper_values(report: Report) -> bool:
    """Does the paper give a number for some cell? (Not for a task it never ran, MPE's.)"""
    return any(cell.paper is not None for row in report.rows for cell in row.cells.values())


def report_markdown(report: Report) -> str:
    """The report as Markdown that reads well in a GitHub README."""
    beside_paper = has_paper_values(report)
    out = [f"## {report.name}: ours vs the paper" if beside_paper else f"## {report.name}", ""]
    if report.description:
        out += [_md_escape(report.description), ""]
    header = ["Algorithm"]
    for column in COLUMNS:
        header += [COLUMN_TITLES[column], "paper (ours − paper)"][: 2 if beside_paper else 1]
    header.append("seeds")
    out += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in report.rows:
        cells = [_md_escape(row.label)]
        for column in COLUMNS:
            cell = row.cells[column]
            cells.append(format_interval(cell.interval) + seed_note(cell, row))
            if beside_paper:
                paper = _fmt(cell.paper)
                cells.append(paper if cell.diff is None else f"{paper} ({cell.diff:+.3f})")
        cells.append(row_seeds(row))
        out.append("| " + " | ".join(cells) + " |")
    out += ["", budget_line(report) + ".", "", method_line(report), ""]
    out += [*(f"{_md_escape(note)}\n" for note in report.notes)]

    out += _beyond_paper_section(report)
    out += _claims_section(report)
    out += _measures_section(report)
    out += _curves_section(report)
    out += _precision_section(report)
    out += _runs_section(report)
    missing = missing_runs(report)
    if missing:
        out += ["### Missing runs", "", *(f"- {_md_escape(line)}" for line in missing), ""]
    return "\n".join(out)
