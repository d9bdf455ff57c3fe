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
    out: Annotated[
        Path | None, typer.Option(help="Run directory [default: runs/NAME-sSEED].")
    ] = None,
    episodes_scale: Annotated[
        float, typer.Option(help="Multiply phase lengths and window N.")
    ] = 1.0,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the run in --out.")] = False,
    threads: Annotated[
        int | None, typer.Option(help="Torch and numba threads [default: free cores].")
    ] = None,
    quiet: Annotated[
        bool, typer.Option("--quiet", help="A log line per window, no live bar.")
    ] = False,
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
    no_shield: Annotated[
        bool, typer.Option("--no-shield", help="No execution-time shield.")
    ] = False,
    shield_from: Annotated[
        Path | None, typer.Option(help="Use this DS run's final shield.")
    ] = None,
    thresholds: Annotated[
        str | None, typer.Option(help="A dynamic shield at e.g. col=0.15,cross=0.25.")
    ] = None,
    json_out: Annotated[
        bool, typer.Option("--json", help="Print JSON instead of a table.")
    ] = False,
) -> None:
    """Evaluate a trained policy under its own shield, none, another run's, or given thresholds."""
    import json

    from dsmarl.training import RunInputError, evaluate_run, parse_thresholds

    try:
        parsed = parse_thresholds(thresholds) if thresholds else None
        result = evaluate_run(
            run_dir,
            episodes=episodes,
            no_shield=no_shield,
            shield_from=shield_from,
            thresholds=parsed,
        )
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
    for key in (
        "success_rate",
        "unsafety_rate",
        "unsafety_rate_col",
        "unsafety_rate_cross",
        "out_of_arena_rate",
        "timeout_rate",
        "intervention_rate",
        "mean_return",
        "mean_length",
    ):
        table.add_row(key, *(f"{c[key]:.3f}" for c in columns.values()))
    console.print(table)


def _print_eval(result: dict, title: str) -> None:
    _print_rates({"shielded": result["shielded"], "unshielded": result["unshielded"]}, title)
    training = result["training"]
    console.print(
        f"training: {training['episodes']} episodes, total unsafety rate "
        f"{training['total_unsafety_rate']:.3f}, final thresholds "
        + (", ".join(f"{k} {v:.3f}" for k, v in result["thresholds"].items()) or "none")
    )


@app.command()
def reproduce(
    target: Annotated[str, typer.Argument(help="table1, fig3, fig4, fig5, all, or a recipe file.")],
    budget: Annotated[
        str, typer.Option(help="smoke, quick or paper (a budget of the recipe).")
    ] = "paper",
    seeds: Annotated[
        int | None, typer.Option(help="Seeds per row [default: the recipe's, 3].")
    ] = None,
    jobs: Annotated[int | None, typer.Option(help="Runs at a time [default: free cores].")] = None,
    executor: Annotated[str, typer.Option(help="local (process pool) or ray.")] = "local",
    address: Annotated[
        str | None, typer.Option(help="Ray cluster address [default: a local Ray].")
    ] = None,
    out: Annotated[Path, typer.Option(help="Root of the run directories.")] = Path("runs"),
    threads: Annotated[
        int | None, typer.Option(help="Threads per run [default: cores / jobs].")
    ] = None,
    rows: Annotated[
        str | None, typer.Option(help="Train only these rows (comma-separated labels).")
    ] = None,
) -> None:
    """Train what a paper artefact needs (skipping finished runs), then report and plot."""
    from dsmarl.experiments.reproduce import reproduce as run_recipe
    from dsmarl.spec import SpecError

    if executor not in ("local", "ray"):
        raise fail(f"--executor must be local or ray, got {executor!r}")
    try:
        result = run_recipe(
            target, budget=budget, seeds=seeds, jobs=jobs, executor=executor,
            address=address, out=out, threads=threads, console=errors,
            rows=[r.strip() for r in rows.split(",")] if rows else None,
        )  # fmt: skip
    except (SpecError, FileNotFoundError, ValueError) as error:
        raise fail(str(error)) from None
    for name, report_dir in result.reports.items():
        console.print(f"{name}: report in {report_dir}", highlight=False)
    if result.failed:
        raise fail(f"{len(result.failed)} run(s) failed; see above", code=1)


@app.command()
def report(
    report_dir: Annotated[Path, typer.Argument(help="A report directory, e.g. runs/quick/table1.")],
) -> None:
    """Print a reproduction's report again (and rewrite its files) from its runs."""
    from dsmarl.experiments.reproduce import report_again

    try:
        report_again(report_dir, console)
    except FileNotFoundError as error:
        raise fail(str(error)) from None


@app.command()
def plot(
    run_dirs: Annotated[list[Path] | None, typer.Argument(help="Run directories to draw.")] = None,
    recipe: Annotated[str | None, typer.Option(help="Draw a recipe's figures (fig3...).")] = None,
    budget: Annotated[str, typer.Option(help="The recipe's budget.")] = "paper",
    runs_root: Annotated[Path, typer.Option("--runs", help="Root of the run directories.")] = Path(
        "runs"
    ),
    out: Annotated[Path, typer.Option(help="Where the figures go.")] = Path("figures"),
) -> None:
    """Draw training curves (success and unsafety rates, thresholds, shield rates), PNG and PDF."""
    from dsmarl.experiments.plots import plot_runs

    if recipe is not None:
        from dsmarl.experiments.expand import expand
        from dsmarl.experiments.recipe import load_recipe
        from dsmarl.experiments.reproduce import find_recipe, write_figures

        try:
            path = find_recipe(recipe)
            written = write_figures(
                load_recipe(path), expand(load_recipe(path), path, budget, runs_root), out
            )
        except FileNotFoundError as error:
            raise fail(str(error)) from None
    elif run_dirs:
        missing = [str(p) for p in run_dirs if not (p / "metrics.csv").exists()]
        if missing:
            raise fail(f"not run directories (no metrics.csv): {', '.join(missing)}")
        written = plot_runs(run_dirs, out)
    else:
        raise fail("give run directories or --recipe NAME")
    for path in written:
        console.print(str(path), highlight=False)


@app.command()
def render(
    run_dir: Annotated[Path | None, typer.Argument(help="A run whose trained policy acts.")] = None,
    policy: Annotated[
        str, typer.Option(help="Without a run: random, backup or scripted.")
    ] = "scripted",
    episodes: Annotated[int, typer.Option(help="Episodes in the GIF.")] = 1,
    seed: Annotated[int, typer.Option(help="Seed of the rendered episodes.")] = 0,
    no_shield: Annotated[
        bool, typer.Option("--no-shield", help="Trained policy without its shield.")
    ] = False,
    out: Annotated[Path, typer.Option(help="GIF file to write.")] = Path("flocking.gif"),
) -> None:
    """Write a GIF of one environment: a trained policy (with its shield) or a built-in one."""
    from dsmarl.envs.flocking import render_gif

    if run_dir is not None:
        from dsmarl.training import RunInputError
        from dsmarl.training.policy_eval import shielded_policy

        try:
            spec, act = shielded_policy(run_dir, shield=not no_shield)
        except RunInputError as error:
            raise fail(str(error)) from None
        written = render_gif(out, act, episodes, seed, spec.env.task_options())
    else:
        if policy not in ("random", "backup", "scripted"):
            raise fail(f"--policy must be random, backup or scripted, got {policy!r}")
        backup = None
        if policy == "backup":
            from dsmarl.shield import DynamicShield
            from dsmarl.spec import EnvSpec, ShieldSpec

            backup = DynamicShield.from_spec(ShieldSpec(), EnvSpec()).backup
        written = render_gif(out, policy, episodes, seed, backup_policy=backup)
    console.print(f"wrote {written}", highlight=False)
