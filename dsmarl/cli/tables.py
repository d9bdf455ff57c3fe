"""The tables `dsmarl train` and `dsmarl eval` print: a run's rates, shielded and not."""

from __future__ import annotations

from typing import Any

from rich.markup import escape

from dsmarl.cli.errors import console


def shield_words(shield: Any) -> str:
    if not isinstance(shield, dict):
        return str(shield)
    thresholds = ", ".join(f"{k} {v:.3g}" for k, v in shield.get("thresholds", {}).items())
    source = shield.get("own") or (f"from {shield['from']}" if "from" in shield else "dynamic")
    return f"{source}" + (f" at {thresholds}" if thresholds else "")


def print_rates(columns: dict[str, dict], title: str) -> None:
    from rich.table import Table

    table = Table(title=escape(title), title_justify="left")
    table.add_column("rate")
    for name in columns:
        table.add_column(name, justify="right")
    # The task's rates in the order evaluations give them: its own ends, and each event's
    # unsafety rate (unsafety_rate_<event>) beside the combined one.
    first = next(iter(columns.values()))
    rates = [key for key in first if key.endswith("_rate") or key.startswith("unsafety_rate_")]
    keys = [*rates, "mean_return", "mean_length"]
    for key in keys:
        table.add_row(key, *(f"{c[key]:.3f}" for c in columns.values()))
    console.print(table)


def print_eval(result: dict, title: str) -> None:
    print_rates({"shielded": result["shielded"], "unshielded": result["unshielded"]}, title)
    training = result["training"]
    console.print(
        f"training: {training['episodes']} episodes, total unsafety rate "
        f"{training['total_unsafety_rate']:.3f}, final thresholds "
        + (", ".join(f"{k} {v:.3f}" for k, v in result["thresholds"].items()) or "none")
    )
