"""The dsmarl command line. Thin: parse arguments, call the library, render with rich."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from dsmarl import __version__

app = typer.Typer(
    name="dsmarl",
    help="Safe multi-agent RL via dynamic shielding (DS-MARL): train, evaluate, reproduce.",
    no_args_is_help=True,
    rich_markup_mode="rich",
    pretty_exceptions_enable=False,
)
spec_app = typer.Typer(help="Validate, show and describe experiment specs.", no_args_is_help=True)
app.add_typer(spec_app, name="spec")

console = Console()
errors = Console(stderr=True)

BAD_INPUT = 2


def _version(value: bool) -> None:
    if value:
        console.print(f"dsmarl {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
) -> None:
    """Safe multi-agent RL via dynamic shielding (DS-MARL)."""


def fail(message: str, code: int = BAD_INPUT) -> typer.Exit:
    """Print an error without a traceback; `raise fail(...)` exits with `code`."""
    errors.print(f"[bold red]error:[/] {message}", highlight=False, soft_wrap=True)
    return typer.Exit(code)


@spec_app.command("validate")
def spec_validate(
    specs: Annotated[list[Path], typer.Argument(help="Spec files to check.")],
) -> None:
    """Check spec files; exit 0 if all are valid, 2 otherwise."""
    from dsmarl.spec import SpecError, load_spec

    bad = 0
    for path in specs:
        try:
            load_spec(path)
            console.print(f"[green]ok[/] {path}", highlight=False)
        except SpecError as error:
            errors.print(f"[bold red]error:[/] {error}", highlight=False, soft_wrap=True)
            bad += 1
    if bad:
        raise typer.Exit(BAD_INPUT)


@spec_app.command("show")
def spec_show(spec: Annotated[Path, typer.Argument(help="Spec file.")]) -> None:
    """Print the fully resolved spec as YAML, every default filled in."""
    from dsmarl.spec import SpecError, dump_spec, load_spec

    try:
        text = dump_spec(load_spec(spec))
    except SpecError as error:
        raise fail(str(error)) from None
    typer.echo(text, nl=False)


@spec_app.command("schema")
def spec_schema() -> None:
    """Print the JSON Schema of a spec (every field with its description)."""
    from dsmarl.spec import spec_schema as schema

    typer.echo(schema())


@app.command()
def train(
    spec: Annotated[Path, typer.Argument(help="Experiment spec (YAML).")],
    seed: Annotated[int | None, typer.Option(help="Override the spec's seed.")] = None,
    out: Annotated[Path | None, typer.Option(help="Run directory [default: runs/NAME-sSEED].")] = None,
    episodes_scale: Annotated[float, typer.Option(help="Multiply phase lengths and window N.")] = 1.0,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the run in --out.")] = False,
    threads: Annotated[int | None, typer.Option(help="Torch and numba threads [default: free cores].")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", help="A log line per window, no live bar.")] = False,
) -> None:
    """Train one spec into a run directory (DS-MARL, SAILR or plain MADDPG / MATD3)."""
    from dsmarl.spec import SpecError
    from dsmarl.training import LogReporter, RichReporter, RunFailed, RunInputError, prepare_spec
    from dsmarl.training import train as train_run

    try:
        resolved = prepare_spec(spec, seed=seed, episodes_scale=episodes_scale)
        run_dir = out or Path("runs") / f"{resolved.name}-s{resolved.seed}"
        reporter = LogReporter() if quiet else RichReporter(errors)
        result = train_run(resolved, run_dir, resume=resume, threads=threads, reporter=reporter)
    except (SpecError, RunInputError, ValueError) as error:
        raise fail(str(error)) from None
    except RunFailed as error:
        raise fail(str(error), code=1) from None
    _print_eval(result, title=f"{resolved.name} (seed {resolved.seed}) -> {run_dir}")


@app.command("eval")
def eval_command(
    run_dir: Annotated[Path, typer.Argument(help="A finished run directory.")],
    episodes: Annotated[int | None, typer.Option(help="Episodes [default: the spec's].")] = None,
    no_shield: Annotated[bool, typer.Option("--no-shield", help="No execution-time shield.")] = False,
    shield_from: Annotated[Path | None, typer.Option(help="Use this DS run's final shield.")] = None,
    thresholds: Annotated[str | None, typer.Option(help="A dynamic shield at e.g. col=0.15,cross=0.25.")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
) -> None:
    """Evaluate a trained policy under its own shield, none, another run's, or given thresholds."""
    import json

    from dsmarl.training import RunInputError, evaluate_run, parse_thresholds

    try:
        parsed = parse_thresholds(thresholds) if thresholds else None
        result = evaluate_run(run_dir, episodes=episodes, no_shield=no_shield, shield_from=shield_from, thresholds=parsed)
    except RunInputError as error:
        raise fail(str(error)) from None
    if json_out:
        typer.echo(json.dumps(result, indent=2))
    else:
        _print_rates({"evaluation": result}, title=f"{run_dir}: shield {result['shield']}")


def _print_rates(columns: dict[str, dict], title: str) -> None:
    from rich.table import Table

    table = Table(title=title, title_justify="left")
    table.add_column("rate")
    for name in columns:
        table.add_column(name, justify="right")
    for key in ("success_rate", "unsafety_rate", "unsafety_rate_col", "unsafety_rate_cross",
                "out_of_arena_rate", "timeout_rate", "intervention_rate", "mean_return", "mean_length"):
        table.add_row(key, *(f"{c[key]:.3f}" for c in columns.values()))
    console.print(table)


def _print_eval(result: dict, title: str) -> None:
    _print_rates({"shielded": result["shielded"], "unshielded": result["unshielded"]}, title)
    training = result["training"]
    console.print(
        f"training: {training['episodes']} episodes, total unsafety rate "
        f"{training['total_unsafety_rate']:.3f}, thresholds {result['thresholds']}"
    )
