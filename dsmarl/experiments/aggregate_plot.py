"""rliable's aggregate view of a report's rows, from its marl_eval.json (the analysis extra).

For one metric of the final evaluation: each row's interquartile mean (IQM) and mean over its
seeds, and each row's probability of improvement over the first row (P(a seed of the row is
better than a seed of the first)), all with rliable's 95% stratified-bootstrap intervals
(Agarwal et al. 2021). These are beside, not instead of, the report's own t-intervals and
Welch tests (design §11): with 3-5 seeds a bootstrap interval is about the seeds' range.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from dsmarl.experiments.marl_eval import FILE

REPS = 2000
LOWER_IS_BETTER = ("unsafety_rate", "unshielded_unsafety_rate", "total_unsafety_rate")


def score_matrices(data: dict[str, Any], metric: str) -> dict[str, np.ndarray]:
    """{algorithm: (runs, 1) scores}: each run's absolute metric, averaged over its list."""
    [tasks] = data.values()
    [algorithms] = tasks.values()
    scores = {}
    for algorithm, runs in algorithms.items():
        values = [
            float(np.mean(run["absolute_metrics"][metric]))
            for run in runs.values()
            if metric in run.get("absolute_metrics", {})
        ]
        if values:
            scores[algorithm] = np.array(values).reshape(-1, 1)
    return scores


def rliable_aggregates(
    scores: dict[str, np.ndarray], metric: str, reps: int = REPS, seed: int = 0
) -> dict[str, Any]:
    """IQM and mean per algorithm, and the probability of improvement of each over the first,
    with rliable's stratified-bootstrap 95% intervals (a fixed seed: the same numbers again)."""
    from rliable import library, metrics

    def iqm_and_mean(x: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)])

    def estimates(score_dict, func):
        # rliable draws from numpy's global generator besides the one it is given: seed both,
        # so that the same scores give the same intervals
        np.random.seed(seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)  # arch's notice about random_state
            return library.get_interval_estimates(
                score_dict, func, reps=reps, random_state=np.random.RandomState(seed)
            )

    points, intervals = estimates(scores, iqm_and_mean)
    sign = -1.0 if metric in LOWER_IS_BETTER else 1.0
    names = list(scores)
    pairs = {f"{a},{names[0]}": (sign * scores[a], sign * scores[names[0]]) for a in names[1:]}
    improvement, improvement_intervals = ({}, {})
    if pairs:
        improvement, improvement_intervals = estimates(pairs, metrics.probability_of_improvement)
    return {
        "metric": metric,
        "iqm": {a: float(points[a][0]) for a in names},
        "iqm_interval": {a: intervals[a][:, 0].tolist() for a in names},
        "mean": {a: float(points[a][1]) for a in names},
        "mean_interval": {a: intervals[a][:, 1].tolist() for a in names},
        "improvement": {k: float(v) for k, v in improvement.items()},
        "improvement_interval": {k: np.ravel(v).tolist() for k, v in improvement_intervals.items()},
        "seeds": {a: int(scores[a].shape[0]) for a in names},
    }


def plot_aggregates(
    report_dir: str | Path, metric: str, out: str | Path, reps: int = REPS
) -> list[Path]:
    """Draw the aggregate view of a report directory's marl_eval.json; PNG and PDF."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    report_dir, out = Path(report_dir), Path(out)
    source = report_dir / FILE
    if not source.exists():
        raise FileNotFoundError(
            f"{report_dir} has no {FILE}; `dsmarl report {report_dir}` writes it"
        )
    scores = score_matrices(json.loads(source.read_text()), metric)
    if not scores:
        raise ValueError(f"no run in {source} has the metric {metric!r}")
    result = rliable_aggregates(scores, metric, reps=reps)
    names = list(scores)
    figure, (left, right) = plt.subplots(1, 2, figsize=(9, 0.45 * len(names) + 1.6))
    rows = np.arange(len(names))
    for key, offset, marker in (("iqm", -0.15, "o"), ("mean", 0.15, "s")):
        low = [result[f"{key}_interval"][a][0] for a in names]
        high = [result[f"{key}_interval"][a][1] for a in names]
        point = [result[key][a] for a in names]
        left.errorbar(
            point, rows + offset, xerr=[np.subtract(point, low), np.subtract(high, point)],
            fmt=marker, capsize=3, label="IQM" if key == "iqm" else "mean",
        )  # fmt: skip
    left.set_yticks(rows, [f"{a} ({result['seeds'][a]})" for a in names])
    left.invert_yaxis()
    left.set_xlabel(metric)
    left.legend(fontsize=8)
    pairs = list(result["improvement"])
    if pairs:
        point = [result["improvement"][p] for p in pairs]
        low = [result["improvement_interval"][p][0] for p in pairs]
        high = [result["improvement_interval"][p][1] for p in pairs]
        y = np.arange(len(pairs))
        right.errorbar(
            point, y, xerr=[np.subtract(point, low), np.subtract(high, point)], fmt="o", capsize=3
        )
        right.axvline(0.5, color="grey", lw=0.8, ls="--")
        right.set_yticks(y, [p.split(",")[0] for p in pairs])
        right.invert_yaxis()
        right.set_xlim(0, 1)
        better = "lower" if metric in LOWER_IS_BETTER else "higher"
        right.set_xlabel(f"P(row's {metric} {better} than {names[0]}'s)")
    figure.suptitle(
        "rliable: interquartile mean and probability of improvement, 95% stratified-bootstrap "
        "intervals over seeds\n(the report's own t-intervals and Welch tests: report.md)",
        fontsize=9,
    )
    figure.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for suffix in ("png", "pdf"):
        path = out / f"{report_dir.name}-{metric}-rliable.{suffix}"
        figure.savefig(path, dpi=150)
        written.append(path)
    plt.close(figure)
    return written
