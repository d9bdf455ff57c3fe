"""A report's task measures during training: each row's periodic greedy evaluations.

A final evaluation says where a row ended; the periodic ones (metrics.csv's `eval_<measure>`,
every `evaluation.every_windows` windows) say whether it was still learning there, which decides
whether a budget was long enough to judge a claim on. Only recipes with `measures` get them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from dsmarl.experiments.report_model import Cell, MeasureCurve
from dsmarl.experiments.stats import t_interval
from dsmarl.training.run_dir import RunDir


def _periodic_values(path: Path, measure: str) -> dict[int, float]:
    """Episodes trained -> the periodic evaluation's value of `measure`, in one run."""
    column = f"eval_{measure}"
    values = {}
    for row in RunDir(path).metric_rows():
        text = row.get(column)
        if text and math.isfinite(float(text)):
            values[int(row["episodes"])] = float(text)
    return values


def measure_curves(
    measures: Sequence[str],
    rows: dict[str, list[tuple[int | None, Path]]],
    confidence: float,
) -> list[MeasureCurve]:
    """rows: row label -> (seed, run directory) of each finished run. One curve per row and
    measure: at each episode count some seed evaluated at, the cell over the seeds that did."""
    curves = []
    for label, runs in rows.items():
        for measure in measures:
            per_seed = [(seed, _periodic_values(path, measure)) for seed, path in runs]
            episodes = sorted({episode for _, values in per_seed for episode in values})
            if not episodes:
                continue
            points = []
            for episode in episodes:
                kept = [(seed, values[episode]) for seed, values in per_seed if episode in values]
                numbers = [value for _, value in kept]
                interval = t_interval(numbers, confidence)
                seeds = [seed for seed, _ in kept]
                points.append(Cell(measure, seeds, numbers, len(runs), interval, None, True))
            curves.append(MeasureCurve(label, measure, episodes, points))
    return curves
