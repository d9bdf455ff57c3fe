"""A reproduction's runs in marl-eval's JSON layout, which the field's tools read.

marl-eval (Gorsane et al. 2022; instadeepai/marl-eval, its README's "Data Structure for Raw
Experiment data") and rliable (Agarwal et al. 2021), on which it builds, take

    {environment: {task: {algorithm: {run: {
        "step_<k>": {"step_count": int, metric: [values]}, ...,
        "absolute_metrics": {metric: [values]}}}}}}

with a list of evaluation values per metric. dsmarl writes one such file per report
(`marl_eval.json` beside report.json): the algorithms are the recipe's rows, a run is a seed
(`seed_<s>`), `absolute_metrics` is the final evaluation (eval.json), and each periodic
evaluation of metrics.csv is a step at its environment steps. A rate over the evaluation's
episodes is the mean of its episodes' 0/1 outcomes, so it is written as a one-value list, the
episodes' mean: marl-eval and rliable average the list first, which gives the same number.

Metrics: success_rate and unsafety_rate (under the method's execution-time shield),
unshielded_success_rate and unshielded_unsafety_rate, episode_return (each agent's summed
rewards, averaged over the agents), total_unsafety_rate (over all training episodes; final
only), and the task's own measures.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import yaml

from dsmarl.common.files import atomic_write_text
from dsmarl.experiments.report_model import Report

FILE = "marl_eval.json"
_FINAL = {
    "success_rate": ("shielded", "success_rate"),
    "unsafety_rate": ("shielded", "unsafety_rate"),
    "unshielded_success_rate": ("unshielded", "success_rate"),
    "unshielded_unsafety_rate": ("unshielded", "unsafety_rate"),
    "episode_return": ("shielded", "mean_return"),
    "total_unsafety_rate": ("training", "total_unsafety_rate"),
}
_PERIODIC = {
    "success_rate": "eval_success_rate",
    "unsafety_rate": "eval_unsafety_rate",
    "unshielded_success_rate": "eval_unshielded_success_rate",
    "unshielded_unsafety_rate": "eval_unshielded_unsafety_rate",
}


def environment_and_task(report: Report) -> tuple[str, str]:
    """marl-eval's environment and task names, from a run's resolved spec: the flocking task,
    or a PettingZoo factory's package and module (mpe2, simple_spread_v4)."""
    for row in report.rows:
        for run in row.runs:
            spec_file = None if run.path is None else Path(run.path) / "spec.yaml"
            if spec_file is not None and spec_file.exists():
                env = yaml.safe_load(spec_file.read_text()).get("env") or {}
                if env.get("kind", "flocking") == "flocking":
                    return "dsmarl", "flocking_navigation"
                module = str(env.get("factory", "task")).rpartition(":")[0]
                package, _, name = module.rpartition(".")
                return (package or module, name or module)
    return "dsmarl", "unknown"


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def run_entry(run_dir: Path) -> dict[str, Any] | None:
    """One run's steps and absolute metrics, or None when it has no final evaluation."""
    evaluation_file = run_dir / "eval.json"
    if not evaluation_file.exists():
        return None
    evaluation = json.loads(evaluation_file.read_text())
    final: dict[str, list[float]] = {}
    for metric, (part, key) in _FINAL.items():
        value = _number(evaluation.get(part, {}).get(key))
        if value is not None:
            final[metric] = [value]
    for name, value in (evaluation.get("shielded", {}).get("measures") or {}).items():
        if _number(value) is not None:
            final[name] = [float(value)]
    entry: dict[str, Any] = {}
    metrics_file = run_dir / "metrics.csv"
    if metrics_file.exists():
        with open(metrics_file, newline="") as file:
            rows = [row for row in csv.DictReader(file) if row.get("eval_success_rate")]
        for step, row in enumerate(rows):
            point: dict[str, Any] = {"step_count": int(row["env_steps"])}
            columns = dict(_PERIODIC)
            columns.update({key[5:]: key for key in row if key.startswith("eval_")})
            for metric, column in columns.items():
                if row.get(column):
                    point[metric] = [float(row[column])]
            entry[f"step_{step}"] = point
    entry["absolute_metrics"] = final
    return entry


def marl_eval_data(report: Report, environment: str, task: str) -> dict[str, Any]:
    """The report's rows (trained runs; the execution-shield rows are evaluations of them, not
    algorithms) in marl-eval's layout."""
    algorithms: dict[str, Any] = {}
    for row in report.rows:
        runs = {}
        for run in row.runs:
            entry = None if run.path is None or run.status != "ok" else run_entry(Path(run.path))
            if entry is not None:
                runs[f"seed_{run.seed}"] = entry
        if runs:
            algorithms[row.label] = runs
    return {environment: {task: algorithms}}


def write_marl_eval(report: Report, out_dir: Path) -> Path:
    environment, task = environment_and_task(report)
    path = Path(out_dir) / FILE
    data = marl_eval_data(report, environment, task)
    atomic_write_text(path, json.dumps(data, indent=2, allow_nan=False) + "\n")
    return path
