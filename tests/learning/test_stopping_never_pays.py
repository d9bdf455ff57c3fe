"""Being stopped never pays, on a task whose every reward is negative (design §5, what each
method stores): simple_spread's only phase 1 at a small budget (spread-termination.yaml).

Under `stop_target: absorbing` a shield termination is worth about 0 there against about -15 for
going on, so once the learner starts to update it learns to be terminated: at this budget the
termination rate over the last 10 windows reached 0.97, against 0.65 over the windows before the
first update. Under the default `continue` it must not rise above that.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from optional_packages import needs_mpe2

from dsmarl.spec import load_spec
from dsmarl.training import train
from dsmarl.training.run_dir import RunDir

pytestmark = pytest.mark.slow  # about 20 s of training

SPEC = Path(__file__).with_name("spread-termination.yaml")


@needs_mpe2
def test_only_phase_1_does_not_learn_to_be_terminated(tmp_path):
    spec = load_spec(SPEC)
    assert spec.shield.stop_target == "continue"
    train(spec, tmp_path / "run", threads=1)
    rows = RunDir(tmp_path / "run").metric_rows()
    rate = np.array([float(row["shield_termination_rate"]) for row in rows])
    learning = np.array([int(row["update_rounds"]) > 0 for row in rows])
    before = rate[~learning].mean()
    last = rate[-10:].mean()
    assert learning.sum() >= 3 * (~learning).sum(), "the budget must leave time to learn"
    assert last <= before, (
        f"termination rate {last:.3f} over the last 10 windows, {before:.3f} before learning"
    )
