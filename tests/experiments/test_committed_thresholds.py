"""Every committed run of a spec_version 2 dynamic shield kept its thresholds where Eq. (1) must
keep them (design §4, the thresholds): at or above each metric's contact value (its floor) and
on the grid initial - k * delta, read from the run's own metrics.csv and spec.yaml."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from optional_packages import mpe_marked

from dsmarl.shield.thresholds import grid_value
from dsmarl.spec import load_spec

ROOT = Path(__file__).resolve().parents[2]


def _version_2_runs() -> list[Path]:
    """Every committed run of a spec_version 2 dynamic shield (at least the simple_spread rows)."""
    runs = []
    for spec_file in sorted((ROOT / "docs" / "results").glob("*/*/spec.yaml")):
        text = spec_file.read_text()
        dynamic = (
            "\n  kind: dynamic\n" in text
        )  # the shield's kind: the only one whose thresholds move
        if "spec_version: 2" in text.splitlines()[:3] and dynamic:
            runs.append(spec_file.parent)
    return runs


RUNS = _version_2_runs()
assert len(RUNS) >= 25, RUNS  # simple_spread: DS, only phase 1, stores proposed x 2, 5 seeds each


@pytest.mark.parametrize("run", mpe_marked(RUNS, ids=lambda run: run.name))
def test_thresholds_stay_on_their_grid_at_or_above_contact(run):
    spec = load_spec(run / "spec.yaml")
    assert spec.shield.kind == "dynamic"
    rows = list(csv.DictReader((run / "metrics.csv").open()))
    for category, floor in zip(spec.shield.categories, spec.threshold_floors(), strict=True):
        threshold = category.threshold
        values = [float(row[f"threshold_{category.name}"]) for row in rows]
        assert floor is not None and min(values) >= floor, (category.name, min(values), floor)
        for value in values:
            steps = round((threshold.initial - value) / threshold.delta)
            assert value == grid_value(threshold.initial, steps, threshold.delta), value


def test_a_version_1_floor_and_grid_differ_from_version_2s():
    """What the test above rules out, on a spec_version 1 run: 14 steps of 0.05 down from 0.8
    in floating point are not the grid's 0.1."""
    th = 0.8
    for _ in range(14):
        th -= 0.05
    assert th != grid_value(0.8, 14, 0.05) == 0.1
