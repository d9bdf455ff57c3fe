"""A trainer restored mid-window closes its windows where the uninterrupted one does, from its own
checkpoint, from one written before the window clock had a state of its own, and from one whose
threshold controller kept no open window (its counts were the window statistics')."""

from __future__ import annotations

import copy

import pytest
import torch

from dsmarl.training.trainer import Trainer


def _until_mid_window(trainer: Trainer) -> None:
    """Past two windows, inside a window whose episodes so far had an unsafety."""
    while (
        trainer.clock.filled == 0
        or trainer.counters.windows < 2
        or not any(trainer.controller.state_dict()["counts"])
    ):
        trainer.step()


def _rows(trainer: Trainer, windows: int) -> list[dict]:
    rows: list[dict] = []
    while len(rows) < windows:
        rows += trainer.step()
    return rows


@pytest.mark.parametrize("legacy", ["none", "clock", "controller"])
def test_restored_mid_window_the_next_windows_are_the_same(tiny_spec, change, legacy: str):
    torch.set_num_threads(1)
    # A crowded flock, so that a window holds an unsafe episode before the tiny run ends.
    spec = change(tiny_spec, env={"n_agents": 5, "start_half_height": 0.5, "n_obstacles": 8})
    original = Trainer(spec)
    _until_mid_window(original)
    state = copy.deepcopy(original.state_dict())
    if legacy == "clock":
        state["windows"]["count"] = state.pop("clock")["filled"]
    if legacy == "controller":
        controller = state["controller"]
        assert controller["filled"] > 0 and any(controller["counts"])  # a window with events
        controller["episodes"] -= controller["filled"]  # the last window end, as once written
        controller["counts"] = [0] * len(controller["counts"])
        controller["filled"] = 0
    restored = Trainer(spec)
    restored.load_state_dict(state)
    assert restored.clock.state_dict() == original.clock.state_dict()
    assert restored.controller.state_dict() == original.controller.state_dict()
    after_restore = _rows(restored, 3)
    torch.set_rng_state(state["torch_rng"])  # the global stream, as the original left it
    assert after_restore == _rows(original, 3)
    assert restored.controller.state_dict() == original.controller.state_dict()
