"""`dsmarl reproduce`: recipe -> runs -> executor -> report and figures.

Finished runs are skipped and unfinished ones resumed, so an interrupted reproduction is simply
run again.  Runs are shared between recipes: Figure 3's runs are Table I's.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

from rich.console import Console

from dsmarl.common.cores import free_cores
from dsmarl.common.lock import DirectoryLocked
from dsmarl.experiments.budget_dir import BudgetDir
from dsmarl.experiments.executors import (
    NOT_STARTED,
    Outcome,
    default_threads,
    pending,
    ray_connection,
    run_local,
    run_ray,
)
from dsmarl.experiments.progress_table import RunOverview
from dsmarl.experiments.recipe import TARGETS, RecipeSpec, find_recipe, load_recipe
from dsmarl.experiments.recipe_outputs import write_outputs
from dsmarl.experiments.run_requests import (
    RunRequest,
    expand,
    refuse_runs_of_other_specs,
)
from dsmarl.training.manifest import git_commit, now
from dsmarl.training.run import check_device
from dsmarl.training.run_dir import RunDir
from dsmarl.training.stop_signals import Interrupted, StopSignals, signal_name


@dataclass
class Reproduction:
    outcomes: list[Outcome] = field(default_factory=list)
    reports: dict[str, Path] = field(default_factory=dict)
    figures: list[Path] = field(default_factory=list)

    @property
    def failed(self) -> list[Outcome]:
        return [o for o in self.outcomes if not o.ok]


@dataclass(frozen=True)
class Plan:
    """What a reproduction will do: every run it reports, and which of them it trains."""

    budget: str
    requests: list[RunRequest]
    todo: list[RunRequest]
    not_selected: int
    jobs: int
    threads: int
    estimate_s: float | None
    rate_source: str

    def describe(self) -> str:
        finished = len(self.requests) - len(self.todo) - self.not_selected
        lines = [
            f"{len(self.requests)} runs at budget {self.budget!r}: {finished} finished, "
            f"{len(self.todo)} to train ({self.jobs} at a time, {self.threads} thread(s) each)"
            + (f", {self.not_selected} not selected by --rows" if self.not_selected else "")
        ]
        if self.todo and self.estimate_s is not None:
            lines.append(
                f"estimated wall time {_duration(self.estimate_s)} ({self.rate_source}; "
                "runs with a shield are faster, unfinished runs resume)"
            )
        lines += [f"  train {r.label}, seed {r.seed} -> {r.run_dir}" for r in self.todo]
        return "\n".join(lines)


# Seconds per training episode on one thread of this project's 2-core machine, measured on the
# paper-budget single runs (25-34 min for 100,000 episodes, two runs at a time); used until a
# finished run of the reproduction gives a rate of its own.
REFERENCE_SECONDS_PER_EPISODE = 0.019


def plan_reproduction(
    recipes: list[tuple[Path, RecipeSpec]],
    budget: str,
    out: Path,
    *,
    seeds: int | None = None,
    rows: list[str] | None = None,
    jobs: int | None = None,
    threads: int | None = None,
) -> tuple[Plan, dict[Path, list[RunRequest]]]:
    plans = {path: expand(recipe, path, budget, out, seeds) for path, recipe in recipes}
    unique = list({r.run_dir: r for requests in plans.values() for r in requests}.values())
    if rows is not None:
        known = {r.label for r in unique}
        unknown = [label for label in rows if label not in known]
        if unknown:
            raise ValueError(
                f"--rows: no row {', '.join(map(repr, unknown))}; the rows are "
                + ", ".join(map(repr, sorted(known)))
            )
    refuse_runs_of_other_specs(unique)
    selected = [r for r in unique if rows is None or r.label in rows]
    todo = pending(selected)
    cores = free_cores()
    jobs = max(1, min(jobs or cores, len(todo) or 1))
    threads = threads or default_threads(jobs, cores)
    rate, source = _seconds_per_episode(unique)
    # An unfinished run resumes at its last window (at most a checkpoint's worth is redone).
    episodes = sum(
        r.spec.total_episodes - RunDir(r.run_dir).windows_written() * r.spec.shield.window
        for r in todo
    )
    estimate = episodes * rate / jobs if todo else 0.0
    plan = Plan(budget, unique, todo, len(unique) - len(selected), jobs, threads, estimate, source)
    return plan, plans


def _seconds_per_episode(requests: list[RunRequest]) -> tuple[float, str]:
    seconds = episodes = 0.0
    for request in requests:
        try:
            manifest = RunDir(request.run_dir).manifest() or {}
        except (OSError, ValueError):
            continue
        if manifest.get("status") == "finished" and manifest.get("threads", {}).get("torch") == 1:
            seconds += float(manifest["wall_time_s"])
            episodes += request.spec.total_episodes
    if episodes:
        return seconds / episodes, "rate of this reproduction's finished runs"
    return REFERENCE_SECONDS_PER_EPISODE, "rate measured on this project's 2-core machine"


def _duration(seconds: float) -> str:
    minutes = round(seconds / 60)
    return f"{minutes // 60} h {minutes % 60:02d} min" if minutes >= 60 else f"{minutes} min"


def reproduce(
    target: str | Sequence[str],
    *,
    budget: str = "paper",
    seeds: int | None = None,
    jobs: int | None = None,
    executor: str = "local",
    address: str | None = None,
    out: Path = Path("runs"),
    threads: int | None = None,
    rows: list[str] | None = None,
    dry_run: bool = False,
    console: Console | None = None,
    report_console: Console | None = None,
    device: str = "cpu",
) -> Reproduction:
    """Train what the recipe(s) need at `budget` (each run on the torch `device`), then write
    the report and figures.

    `rows`: train only these row labels (the report shows every row, missing ones as missing).
    Progress goes to `console` (stderr), the report's tables to `report_console` (stdout).
    """
    console = console or Console(stderr=True)
    report_console = report_console or Console()
    if executor not in ("local", "ray"):
        raise ValueError(f"--executor must be local or ray, got {executor!r}")
    if executor == "local" and address is not None:
        raise ValueError("--address names a Ray cluster; it needs --executor ray")
    targets = [target] if isinstance(target, str) else list(target)
    names = list(dict.fromkeys(n for t in targets for n in (TARGETS if t == "all" else (t,))))
    recipes = [(path, load_recipe(path)) for path in map(find_recipe, names)]
    check_device(device)
    plan, plans = plan_reproduction(
        recipes, budget, out, seeds=seeds, rows=rows, jobs=jobs, threads=threads
    )
    plan = replace(plan, todo=[replace(request, device=device) for request in plan.todo])
    console.print(plan.describe(), highlight=False)
    result = Reproduction()
    if dry_run:
        return result
    if plan.todo:
        # Only training needs the budget's lock: a report of finished runs is written beside
        # another reproduction's training (report directories are per recipe, caches atomic).
        _train_plan(plan, recipes, executor, address, BudgetDir.of(out, budget), result, console)
    for path, recipe in recipes:
        report_dir, figures = write_outputs(recipe, path, plans[path], budget, out, report_console)
        result.reports[recipe.name] = report_dir
        result.figures.extend(figures)
    return result


def _train_plan(plan, recipes, executor, address, root: BudgetDir, result, console) -> None:
    """Train the plan's runs, holding the budget directory's lock, logging the invocation.

    SIGTERM or SIGINT is passed on to the runs, which save themselves; the invocation's log
    entry says so, and Interrupted (exit 143 or 130) ends the command: run again, it trains
    what is missing.
    """
    with contextlib.ExitStack() as cluster:
        # Connect before the lock writes anything: an unreachable cluster leaves nothing behind.
        if executor == "ray":
            cluster.enter_context(ray_connection(address))
        _train_with_lock(plan, recipes, executor, address, root, result, console)


def _train_with_lock(plan, recipes, executor, address, root: BudgetDir, result, console) -> None:
    def on_done(outcome: Outcome) -> None:
        result.outcomes.append(outcome)
        root.log_invocation(entry, time.perf_counter() - started, finished())
        if outcome.interrupted is not None:
            if outcome.error != NOT_STARTED:
                console.print(f"[yellow]stopped[/] {outcome.run_dir}: {outcome.error}")
        elif not outcome.ok:
            console.print(f"[red]failed[/] {outcome.run_dir}: {outcome.error}", highlight=False)

    def finished() -> int:
        return sum(o.ok for o in result.outcomes)

    started = time.perf_counter()
    try:
        lock = root.lock().acquire()
    except DirectoryLocked as error:
        raise ValueError(str(error)) from None
    entry = {"recipes": [r.name for _, r in recipes], "started": now(), "git_commit": git_commit(),
             "to_train": len(plan.todo), "jobs": plan.jobs, "threads": plan.threads}  # fmt: skip
    root.log_invocation(entry, 0.0, finished())
    try:
        with StopSignals() as stop, RunOverview(plan.requests, console):
            if executor == "ray":
                run_ray(plan.todo, plan.threads, address, on_done, stop)
            else:
                run_local(plan.todo, plan.jobs, plan.threads, on_done, stop)
        if stop.received is not None:
            saved = sum(
                o.interrupted is not None and o.error != NOT_STARTED for o in result.outcomes
            )
            entry["interrupted"] = {"signal": signal_name(stop.received), "at": now(),
                                    "runs_stopped": saved}  # fmt: skip
    finally:
        root.log_invocation(entry, time.perf_counter() - started, finished())
        lock.release()
    if stop.received is not None:
        raise Interrupted(
            stop.received,
            f"interrupted by {signal_name(stop.received)} after {time.perf_counter() - started:.0f} s: "
            f"{sum(o.ok for o in result.outcomes)} run(s) finished, the others are saved or not "
            "started; run the same `dsmarl reproduce` again to train what is missing",
        )
    console.print(f"training done in {time.perf_counter() - started:.0f} s")
