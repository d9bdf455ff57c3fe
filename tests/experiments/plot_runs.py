"""Run directories written by hand for the plot tests: spec.yaml from a real spec, metrics.csv
with the training loop's own columns and smooth, known curves."""

from __future__ import annotations

import csv
from pathlib import Path

from dsmarl.spec import dump_spec, load_spec
from dsmarl.training.metrics_log import columns_for

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs" / "flocking"


def make_run(root: Path, spec_file: str, seed: int, windows: int, offset: float = 0.0) -> Path:
    """A run directory of `windows` windows of 500 episodes with smooth, known curves."""
    spec = load_spec(SPECS / spec_file).model_copy(update={"seed": seed})
    run = root / f"{spec.name}-s{seed}"
    run.mkdir(parents=True)
    (run / "spec.yaml").write_text(dump_spec(spec))
    categories = [category.name for category in spec.shield.categories]
    dynamic = spec.shield.kind == "dynamic"
    with open(run / "metrics.csv", "w", newline="") as file:
        columns = columns_for(spec.env.events, ("out_of_arena",), categories)  # flocking specs
        writer = csv.DictWriter(file, fieldnames=columns, lineterminator="\n")
        writer.writeheader()
        for window in range(1, windows + 1):
            progress = window / 200
            row = {
                "window": window,
                "episodes": window * 500,
                "phase": 1 if window <= 100 else 2,
                "mode": spec.schedule[0].mode,
                "success_rate": min(1.0, progress + offset),
                "unsafety_rate": max(0.0, 0.3 * (1 - progress) + offset / 10),
                "shield_termination_rate": 0.2 * (1 - progress) if dynamic else 0.0,
                "intervention_rate": 0.01 if spec.shield.kind != "none" else 0.0,
                "wall_time_s": window * 1.5,
            }
            for name in categories:
                row[f"threshold_{name}"] = 0.8 - 0.002 * window if dynamic else ""
            writer.writerow(row)
    return run
