"""Fixtures shared by the plot tests (test_plots.py, test_plot_styles.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
from plot_runs import make_run


@pytest.fixture
def curves(tmp_path: Path) -> dict[str, list[Path]]:
    return {
        "MADDPG": [make_run(tmp_path, "maddpg.yaml", s, 200, 0.01 * s) for s in range(3)],
        "SAILR-MADDPG": [make_run(tmp_path, "sailr-maddpg.yaml", s, 200) for s in range(3)],
        # seed 2 failed after 120 of 200 windows
        "DS-MADDPG": [
            make_run(tmp_path, "ds-maddpg.yaml", s, 120 if s == 2 else 200, 0.02 * s)
            for s in range(3)
        ],
    }
