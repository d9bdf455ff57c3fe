"""The dsmarl command line. Thin: each command converts its arguments and calls one library function.

Errors a person can fix print one `error:` line and exit with the code of their kind
(`dsmarl.cli.errors`, design §13); `--debug` (or DSMARL_DEBUG=1) shows the traceback instead.
"""

from __future__ import annotations

import os
import shlex
import warnings
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from dsmarl import __version__
from dsmarl.cli.errors import (
    BAD_INPUT,
    MACHINE_FAULT,
    RUN_FAILED,
    console,
    errors,
    fail,
    guarded,
    show_warning,
)
from dsmarl.cli.tables import print_eval, print_rates, shield_words

app = typer.Typer(
    name="dsmarl",
    help="Safe multi-agent RL via dynamic shielding (DS-MARL): train, evaluate, reproduce.",
    no_args_is_help=True,
    rich_markup_mode="rich",
    pretty_exceptions_enable=False,
)
spec_app = typer.Typer(help="Validate, show and describe experiment specs.", no_args_is_help=True)
app.add_typer(spec_app, name="spec")

__all__ = ["BAD_INPUT", "MACHINE_FAULT", "RUN_FAILED", "app"]

FLAG = {"metavar": ""}  # flags take no value; show none
TrustPlugins = Annotated[
    bool,
    typer.Option(
        "--trust-plugins",
        help="Import the plugins a run's spec names: their code runs (also DSMARL_TRUST_PLUGINS=1).",
        **FLAG,
    ),
]


def _version(value: bool) -> None:
    if value:
        console.print(f"dsmarl {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version, is_eager=True, help="Print the version.", **FLAG
        ),
    ] = False,
    debug: Annotated[
        bool, typer.Option("--debug", help="Show tracebacks (also DSMARL_DEBUG=1).", **FLAG)
    ] = False,
    portable: Annotated[
        bool,
        typer.Option(
            "--portable",
            help="The same numbers on every x86-64 CPU, slower (also DSMARL_PORTABLE=1; design §14).",
            **FLAG,
        ),
    ] = False,
) -> None:
    """Safe multi-agent RL via dynamic shielding (DS-MARL)."""
    if portable:  # before any command imports numba or torch
        from dsmarl.common.portable import enable

        guarded(enable)()
    if debug:
        os.environ["DSMARL_DEBUG"] = "1"
    else:
        warnings.showwarning = show_warning


@spec_app.command("validate")
@guarded
def spec_validate(
    specs: Annotated[list[Path], typer.Argument(help="Spec files to check.")],
) -> None:
    """Check spec files as `train` would (plugins and registries too); exit 2 if any is invalid."""
    from dsmarl.spec import SpecError
    from dsmarl.training import check_spec

    bad = 0
    for path in specs:
        try:
            check_spec(path)
            console.print(f"[green]ok[/] {escape(str(path))}", highlight=False)
        except (SpecError, OSError) as error:
            errors.print(
                f"[bold red]error:[/] {escape(str(error))}", highlight=False, soft_wrap=True
            )
            bad += 1
    if bad:
        raise typer.Exit(BAD_INPUT)


@spec_app.command("show")
@guarded
def spec_show(spec: Annotated[Path, typer.Argument(help="Spec file.")]) -> None:
    """Print the fully resolved spec as YAML, every default filled in."""
    from dsmarl.spec import dump_spec, load_spec

    typer.echo(dump_spec(load_spec(spec)), nl=False)


@spec_app.command("schema")
def spec_schema() -> None:
    """Print the JSON Schema of a spec (every field with its description)."""
    from dsmarl.spec import spec_schema as schema

    typer.echo(schema())


Device = Annotated[
    str,
    typer.Option(help="Torch device of the learner: cpu, or cuda (cuda:N) where torch sees one."),
]


@app.command()
@guarded
def train(
    spec: Annotated[Path, typer.Argument(help="Experiment spec (YAML).")],
    seed: Annotated[int | None, typer.Option(min=0, help="Override the spec's seed.")] = None,
    out: Annotated[
        Path | None, typer.Option(help="Run directory \\[default: runs/NAME-sSEED].")
    ] = None,
    episodes_scale: Annotated[
        float, typer.Option(help="Multiply phase lengths and window N.")
    ] = 1.0,
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue the run in --out.", **FLAG)
    ] = False,
    threads: Annotated[
        int | None,
        typer.Option(
            min=1, help="Torch and numba threads \\[default: free cores; on --resume, the run's]."
        ),
    ] = None,
    quiet: Annotated[
        bool, typer.Option("--quiet", help="A log line per window, no live bar.", **FLAG)
    ] = False,
    device: Device = "cpu",
) -> None:
    """Train one spec into a run directory (DS-MARL, SAILR or plain MADDPG / MATD3)."""
    from dsmarl.training import LogReporter, RichReporter, prepare_spec
    from dsmarl.training import train as train_run
    from dsmarl.training.run_dir import run_dir_name
    from dsmarl.training.stop_signals import Interrupted, RunInterrupted

    resolved = prepare_spec(spec, seed=seed, episodes_scale=episodes_scale)
    run_dir = out or Path("runs") / run_dir_name(resolved)
    reporter = LogReporter() if quiet else RichReporter(errors)
    try:
        result = train_run(
            resolved, run_dir, resume=resume, threads=threads, reporter=reporter, device=device
        )
    except RunInterrupted as stop:
        again = ["dsmarl", "train", str(spec), "--out", str(run_dir), "--resume"]
        again += ["--seed", str(seed)] if seed is not None else []
        again += ["--episodes-scale", str(episodes_scale)] if episodes_scale != 1.0 else []
        raise Interrupted(stop.signum, f"{stop}; resume with: {shlex.join(again)}") from None
    print_eval(result, title=f"{resolved.name} (seed {resolved.seed}) -> {run_dir}")


@app.command("eval")
@guarded
def eval_command(
    run_dir: Annotated[Path, typer.Argument(help="A finished run directory.")],
    episodes: Annotated[
        int | None, typer.Option(min=1, help="Episodes \\[default: the spec's].")
    ] = None,
    no_shield: Annotated[
        bool, typer.Option("--no-shield", help="No execution-time shield.", **FLAG)
    ] = False,
    shield_from: Annotated[
        Path | None, typer.Option(help="Use this DS run's final shield.")
    ] = None,
    thresholds: Annotated[
        str | None, typer.Option(help="A dynamic shield at e.g. col=0.15,cross=0.25.")
    ] = None,
    final_thresholds: Annotated[
        str | None,
        typer.Option(
            help="last or conservative: re-choose a DS run's final shield (design §12) \\[default: as trained]."
        ),
    ] = None,
    conservative_windows: Annotated[
        int | None,
        typer.Option(min=1, help="Windows of the conservative choice \\[default: the spec's, 10]."),
    ] = None,
    precision_steps: Annotated[
        int,
        typer.Option(
            min=0,
            help="Also the shield's precision: the share of its unsafe verdicts that would crash within this many steps; 0: off.",
        ),
    ] = 0,
    json_out: Annotated[
        bool, typer.Option("--json", help="Print JSON instead of a table.", **FLAG)
    ] = False,
    trust_plugins: TrustPlugins = False,
    device: Device = "cpu",
) -> None:
    """Evaluate a trained policy under its own shield, none, another run's, or given thresholds."""
    import json

    from dsmarl.spec.plugins import trusting_plugins
    from dsmarl.training import evaluate_run, parse_thresholds

    parsed = parse_thresholds(thresholds) if thresholds is not None else None
    with trusting_plugins(trust_plugins):
        result = evaluate_run(
            run_dir, episodes=episodes, no_shield=no_shield, shield_from=shield_from,
            thresholds=parsed, final_thresholds=final_thresholds,
            conservative_windows=conservative_windows, precision_steps=precision_steps,
            device=device,
        )  # fmt: skip
    if json_out:
        typer.echo(json.dumps(result, indent=2))
        return
    title = f"{run_dir}: shield {shield_words(result['shield'])}"
    print_rates({"evaluation": result}, title=title)
    precision = result.get("shield_precision", {})
    for name, counts in precision.items():
        if isinstance(counts, dict):
            share = "" if counts["precision"] is None else f" ({counts['precision']:.3f})"
            console.print(
                f"shield precision {name}: {counts['would_crash']} of {counts['judged_unsafe']} "
                f"unsafe verdicts would crash within {precision['steps']} steps{share}"
            )


@app.command()
@guarded
def reproduce(
    targets: Annotated[
        list[str],
        typer.Argument(
            help="table1, fig3, fig4, fig5, all, or recipe files; several share their runs."
        ),
    ],
    budget: Annotated[
        str, typer.Option(help="smoke, quick or paper (a budget of the recipe).")
    ] = "paper",
    seeds: Annotated[
        int | None,
        typer.Option(min=1, help="Seeds per row \\[default: the budget's in the recipe]."),
    ] = None,
    jobs: Annotated[
        int | None, typer.Option(min=1, help="Runs at a time \\[default: free cores].")
    ] = None,
    executor: Annotated[str, typer.Option(help="local (process pool) or ray.")] = "local",
    address: Annotated[
        str | None,
        typer.Option(help="Ray cluster address (with --executor ray) \\[default: a local Ray]."),
    ] = None,
    out: Annotated[Path, typer.Option(help="Root of the run directories.")] = Path("runs"),
    threads: Annotated[
        int | None, typer.Option(min=1, help="Threads per run \\[default: cores / jobs].")
    ] = None,
    rows: Annotated[
        str | None, typer.Option(help="Train only these rows (comma-separated labels).")
    ] = None,
    dry_run: Annotated[
        bool, typer.Option("--dry-run", help="Print the plan and estimated time only.", **FLAG)
    ] = False,
    device: Device = "cpu",
) -> None:
    """Train what a paper artefact needs (skipping finished runs), then report and plot."""
    from dsmarl.experiments.reproduce import reproduce as run_recipe

    result = run_recipe(
        targets, budget=budget, seeds=seeds, jobs=jobs, executor=executor, address=address,
        out=out, threads=threads, rows=[r.strip() for r in rows.split(",")] if rows else None,
        dry_run=dry_run, console=errors, report_console=console, device=device,
    )  # fmt: skip
    for name, report_dir in result.reports.items():
        errors.print(f"{name}: report in {escape(str(report_dir))}", highlight=False)
    if result.failed:
        raise fail(f"{len(result.failed)} run(s) failed; see above", code=RUN_FAILED)


@app.command()
@guarded
def report(
    report_dir: Annotated[Path, typer.Argument(help="A report directory, e.g. runs/quick/table1.")],
    trust_plugins: TrustPlugins = False,
) -> None:
    """Print a reproduction's report again (and rewrite its files) from its runs."""
    from dsmarl.experiments.recipe_outputs import report_again
    from dsmarl.spec.plugins import trusting_plugins

    with trusting_plugins(trust_plugins):
        report_again(report_dir, console)


@app.command()
@guarded
def plot(
    run_dirs: Annotated[list[Path] | None, typer.Argument(help="Run directories to draw.")] = None,
    recipe: Annotated[str | None, typer.Option(help="Draw a recipe's figures (fig3...).")] = None,
    budget: Annotated[str, typer.Option(help="The recipe's budget.")] = "paper",
    runs_root: Annotated[Path, typer.Option("--runs", help="Root of the run directories.")] = Path(
        "runs"
    ),
    out: Annotated[Path, typer.Option(help="Where the figures go.")] = Path("figures"),
    aggregate: Annotated[
        Path | None,
        typer.Option(
            help="A report directory: rliable's IQM and probability of improvement of its rows (needs rliable)."
        ),
    ] = None,
    metric: Annotated[
        str, typer.Option(help="With --aggregate: a metric of marl_eval.json.")
    ] = "success_rate",
) -> None:
    """Draw training curves (success and unsafety rates, thresholds, shield rates), PNG and PDF."""
    from dsmarl.experiments.plots import plot_runs
    from dsmarl.experiments.recipe_outputs import recipe_figures

    if sum(x is not None and x != [] for x in (run_dirs, recipe, aggregate)) > 1:
        raise fail("give run directories, --recipe NAME or --aggregate REPORT_DIR, one of them")
    if aggregate is not None:
        from dsmarl.experiments.aggregate_plot import plot_aggregates

        try:
            written = plot_aggregates(aggregate, metric, out)
        except ImportError:
            raise fail("--aggregate needs rliable: pip install -e '.[analysis]'") from None
    elif recipe is not None:
        written = recipe_figures(recipe, budget, runs_root, out)
    elif run_dirs:
        written = plot_runs(run_dirs, out)
    else:
        raise fail("give run directories, --recipe NAME or --aggregate REPORT_DIR")
    for path in written:
        console.print(escape(str(path)), highlight=False)


@app.command()
@guarded
def render(
    run_dir: Annotated[Path | None, typer.Argument(help="A run whose trained policy acts.")] = None,
    policy: Annotated[
        str | None,
        typer.Option(help="Without a run: random, backup or scripted \\[default: scripted]."),
    ] = None,
    episodes: Annotated[int, typer.Option(min=1, help="Episodes in the GIF.")] = 1,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the rendered episodes.")] = 0,
    no_shield: Annotated[
        bool, typer.Option("--no-shield", help="Trained policy without its shield.", **FLAG)
    ] = False,
    out: Annotated[Path, typer.Option(help="GIF file to write.")] = Path("flocking.gif"),
    trust_plugins: TrustPlugins = False,
    device: Device = "cpu",
) -> None:
    """Write a GIF of one environment: a trained policy (with its shield) or a built-in one."""
    from dsmarl.spec.plugins import trusting_plugins
    from dsmarl.training.run_eval import render_run

    with trusting_plugins(trust_plugins):
        written = render_run(
            out,
            run_dir,
            policy=policy,
            episodes=episodes,
            seed=seed,
            shield=not no_shield,
            device=device,
        )
    console.print(f"wrote {escape(str(written))}", highlight=False)
