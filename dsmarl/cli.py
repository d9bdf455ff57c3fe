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
