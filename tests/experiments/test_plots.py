"""Plots: aggregation over seeds (uneven lengths too), phase boundaries, and the files written.

Run directories are written by hand (plot_runs.py: spec.yaml from a real spec, metrics.csv with
the training loop's own columns), so that the curves' values are known and the tests take seconds.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from plot_runs import make_run

from dsmarl.experiments.plots import (
    aggregate,
    auto_smooth,
    figure_boundaries,
    plot_figure,
    plot_runs,
    plot_shield_rates,
    plot_thresholds,
    read_metrics,
)


def test_aggregate_is_mean_and_range_over_seeds(curves):
    runs = [read_metrics(run) for run in curves["MADDPG"]]
    x, mean, low, high = aggregate(runs, "success_rate")
    assert x.tolist() == [500.0 * w for w in range(1, 201)]
    success = np.array([run["success_rate"] for run in runs])
    np.testing.assert_allclose(mean, success.mean(0))
    np.testing.assert_allclose(low, success.min(0))
    np.testing.assert_allclose(high, success.max(0))


def test_aggregate_handles_a_seed_that_stopped_early(curves):
    runs = [read_metrics(run) for run in curves["DS-MADDPG"]]
    x, mean, _, _ = aggregate(runs, "success_rate")
    assert x.size == 200 and np.isfinite(mean).all()
    early = [run["success_rate"][:120] for run in runs]
    np.testing.assert_allclose(mean[:120], np.mean(early, 0))
    late = [run["success_rate"][120:] for run in runs[:2]]  # only the two seeds that went on
    np.testing.assert_allclose(mean[120:], np.mean(late, 0))


def test_aggregate_without_data_is_empty(tmp_path):
    assert aggregate([read_metrics(tmp_path / "nowhere")], "success_rate")[0].size == 0


def test_smoothing_is_a_trailing_running_mean(curves):
    runs = [read_metrics(curves["MADDPG"][0])]
    _, mean, _, _ = aggregate(runs, "unsafety_rate", smooth=3)
    raw = runs[0]["unsafety_rate"]
    assert mean[0] == pytest.approx(raw[0])
    assert mean[1] == pytest.approx(raw[:2].mean())
    assert mean[10] == pytest.approx(raw[8:11].mean())


def test_auto_smoothing_leaves_the_papers_windows_alone():
    assert auto_smooth(np.arange(1, 201) * 500.0) == 1  # N = 500
    assert auto_smooth(np.arange(1, 201) * 15.0) == 7  # N = 15 (quick): ~100 episodes
    assert auto_smooth(np.arange(1, 31) * 1.0) == 3  # never more than a tenth of the run


def test_phase_boundary_comes_from_the_two_phase_spec(curves):
    assert figure_boundaries(curves) == [50_000.0]
    assert figure_boundaries({"MADDPG": curves["MADDPG"]}) == []


def _assert_figure_files(paths: list[Path], stem: Path) -> None:
    assert paths == [stem.with_name(stem.name + ".png"), stem.with_name(stem.name + ".pdf")]
    png, pdf = (path.read_bytes() for path in paths)
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 5_000
    assert pdf.startswith(b"%PDF") and len(pdf) > 5_000


@pytest.mark.slow  # draws and saves figures (matplotlib): the full suite runs it
def test_plot_figure_writes_png_and_pdf(curves, tmp_path):
    stem = tmp_path / "figures" / "fig3"
    _assert_figure_files(plot_figure(curves, stem, "Main experiments (Fig. 3)"), stem)


@pytest.mark.slow  # draws and saves figures (matplotlib): the full suite runs it
def test_the_same_runs_draw_the_same_bytes(curves, tmp_path, monkeypatch):
    # Two drawings a day apart: matplotlib dates a PDF by SOURCE_DATE_EPOCH when it is set.
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    first = plot_figure(curves, tmp_path / "a" / "fig3", "Fig. 3")
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700086400")
    second = plot_figure(curves, tmp_path / "b" / "fig3", "Fig. 3")
    for one, other in zip(first, second, strict=True):
        assert one.read_bytes() == other.read_bytes(), one.name  # a PDF has no creation date


@pytest.mark.slow  # draws and saves figures (matplotlib): the full suite runs it
def test_plot_figure_tolerates_a_row_without_runs(curves, tmp_path):
    stem = tmp_path / "partial"
    paths = plot_figure({**curves, "MATD3": [tmp_path / "failed-run"]}, stem, phase_boundary=None)
    _assert_figure_files(paths, stem)


@pytest.mark.slow  # draws and saves figures (matplotlib): the full suite runs it
def test_thresholds_and_shield_rates(curves, tmp_path):
    _assert_figure_files(plot_thresholds(curves, tmp_path / "th"), tmp_path / "th")
    _assert_figure_files(plot_shield_rates(curves, tmp_path / "rates"), tmp_path / "rates")
    plain = {"MADDPG": curves["MADDPG"]}
    assert plot_thresholds(plain, tmp_path / "none") == []  # no dynamic shield: no figure
    assert plot_shield_rates(plain, tmp_path / "none") == []
    assert not list(tmp_path.glob("none.*"))


@pytest.mark.slow  # draws and saves figures (matplotlib): the full suite runs it
def test_plot_runs_groups_by_spec_name(curves, tmp_path):
    run_dirs = [run for runs in curves.values() for run in runs]
    paths = plot_runs(run_dirs, tmp_path / "plots")
    assert sorted(path.name for path in paths) == sorted(
        f"{stem}.{ext}"
        for stem in ("curves", "thresholds", "shield-rates")
        for ext in ("png", "pdf")
    )
    assert all(path.stat().st_size > 0 for path in paths)


@pytest.mark.slow  # draws and saves figures (matplotlib): the full suite runs it
def test_a_threshold_below_zero_stays_in_view(tmp_path: Path, monkeypatch):
    """With `minimum: null` a threshold can go negative; the axis must not hide it."""
    import dsmarl.experiments.plots as plots

    run = make_run(tmp_path, "ds-maddpg.yaml", 0, windows=600)  # th falls to 0.8 - 1.2 = -0.4
    figures = []
    real_save = plots._save
    monkeypatch.setattr(
        plots, "_save", lambda figure, stem: figures.append(figure) or real_save(figure, stem)
    )
    plot_thresholds({"DS-MADDPG": [run]}, tmp_path / "thresholds")
    bottoms = [axes.get_ylim()[0] for axes in figures[0].axes if axes.get_ylabel() == "threshold"]
    assert len(bottoms) == 2 and all(bottom <= -0.4 for bottom in bottoms)


@pytest.mark.slow  # draws and saves figures (matplotlib): the full suite runs it
def test_shield_reliance_draws_the_periodic_evaluation_with_and_without_the_shield(tmp_path: Path):
    from dsmarl.experiments.plots import plot_shield_reliance

    ds = make_run(tmp_path, "ds-maddpg.yaml", 0, windows=40)
    plain = make_run(tmp_path, "maddpg.yaml", 0, windows=40)
    assert plot_shield_reliance({"DS-MADDPG": [ds]}, tmp_path / "none") == []  # no such column
    with open(ds / "metrics.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    for row in rows:
        if int(row["window"]) % 20 == 0:
            row.update(eval_success_rate="0.8", eval_unsafety_rate="0.1",
                       eval_unshielded_success_rate="0.1", eval_unshielded_unsafety_rate="0.9")  # fmt: skip
    with open(ds / "metrics.csv", "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    paths = plot_shield_reliance({"DS-MADDPG": [ds], "MADDPG": [plain]}, tmp_path / "reliance")
    assert sorted(p.suffix for p in paths) == [".pdf", ".png"]
    x, mean, _, _ = aggregate([read_metrics(ds)], "eval_unshielded_success_rate")
    np.testing.assert_allclose(x, [10_000, 20_000])  # only the evaluated windows
    np.testing.assert_allclose(mean, [0.1, 0.1])


# --- one look per row -----------------------------------------------------------------------
