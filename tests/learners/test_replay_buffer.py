"""Replay buffer: vectorized adds with wrap-around, uniform sampling, exact state round trip."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dsmarl.learners import ReplayBuffer, cost_fields, credit_fields


def _block(start: int, count: int, n: int = 2, d: int = 3) -> dict[str, np.ndarray]:
    """Transitions numbered start..start+count-1; every field encodes its number."""
    ids = np.arange(start, start + count, dtype=np.float32)
    return {
        "obs": np.broadcast_to(ids[:, None, None], (count, n, d)).copy(),
        "actions": np.broadcast_to(ids[:, None, None], (count, n, 2)).copy(),
        "rewards": np.broadcast_to(ids[:, None], (count, n)).copy(),
        "next_obs": np.broadcast_to(ids[:, None, None] + 0.5, (count, n, d)).copy(),
        "terminal": (ids.astype(int) % 3) == 0,
    }


@settings(max_examples=60, deadline=None)
@given(capacity=st.integers(1, 12), blocks=st.lists(st.integers(0, 20), max_size=8))
def test_wrap_around_keeps_the_newest_capacity_transitions(capacity: int, blocks: list[int]):
    buffer = ReplayBuffer(capacity, n_agents=2, obs_dim=3)
    total = 0
    for count in blocks:
        buffer.add(**_block(total, count))
        total += count
    assert len(buffer) == min(total, capacity)
    stored = sorted(buffer.data["rewards"][: len(buffer), 0].tolist())
    assert stored == list(range(max(0, total - capacity), total))
    # each row stays internally consistent (the fields of one transition move together)
    rows = buffer.data
    k = len(buffer)
    assert np.array_equal(rows["obs"][:k, 0, 0], rows["rewards"][:k, 0])
    assert np.array_equal(rows["next_obs"][:k, 1, 2], rows["rewards"][:k, 0] + 0.5)
    assert np.array_equal(rows["terminal"][:k], rows["rewards"][:k, 0].astype(int) % 3 == 0)
    assert buffer.pos == total % capacity


def test_wrap_around_overwrites_oldest_rows_in_place():
    buffer = ReplayBuffer(5, n_agents=2, obs_dim=3)
    buffer.add(**_block(0, 4))
    buffer.add(**_block(4, 3))  # rows 4, 0, 1 get transitions 4, 5, 6
    assert buffer.data["rewards"][:, 0].tolist() == [5, 6, 2, 3, 4]
    assert buffer.pos == 2 and len(buffer) == 5


def test_sampling_is_uniform_over_the_filled_part_and_reproducible():
    buffer = ReplayBuffer(100, n_agents=2, obs_dim=3)
    buffer.add(**_block(0, 40))
    batch = buffer.sample(20_000, np.random.default_rng(0))
    ids = batch["rewards"][:, 0]
    assert ids.min() == 0 and ids.max() == 39  # never the unfilled rows
    counts = np.bincount(ids.astype(int), minlength=40)
    assert counts.min() > 400 and counts.max() < 600  # 500 expected each
    assert batch["obs"].shape == (20_000, 2, 3) and batch["terminal"].dtype == np.bool_
    again = buffer.sample(20_000, np.random.default_rng(0))
    assert all(np.array_equal(batch[k], again[k]) for k in batch)


def test_state_dict_round_trip_is_exact_and_small():
    fields = credit_fields(2, 2, masked=True) | cost_fields(2, 2)
    buffer = ReplayBuffer(10, n_agents=2, obs_dim=3, extra_fields=fields)
    rng = np.random.default_rng(0)

    def extras(count: int) -> dict[str, np.ndarray]:
        return {
            "cost": rng.random((count, 2)).astype(np.float32),
            "next_backup_actions": rng.random((count, 2, 2)).astype(np.float32),
            "own_actions": rng.random((count, 2, 2)).astype(np.float32),
            "absorbed": rng.random((count, 2)) < 0.5,
            "learns": rng.random((count, 2)) < 0.5,
        }

    buffer.add(**_block(0, 7), **extras(7))
    state = buffer.state_dict()
    assert state["data"]["obs"].shape[0] == 7  # only the filled part
    restored = ReplayBuffer(10, n_agents=2, obs_dim=3, extra_fields=fields)
    restored.load_state_dict(state)
    more = {**_block(7, 6), **extras(6)}  # wraps around in both
    buffer.add(**more)
    restored.add(**more)
    assert (restored.pos, len(restored)) == (buffer.pos, len(buffer)) == (3, 10)
    original, copy = buffer.state_dict()["data"], restored.state_dict()["data"]
    assert set(original) == set(fields) | {"obs", "actions", "rewards", "next_obs", "terminal"}
    assert all(np.array_equal(original[k], copy[k]) for k in original)
    a = buffer.sample(50, np.random.default_rng(1))
    b = restored.sample(50, np.random.default_rng(1))
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_bad_input_is_rejected():
    buffer = ReplayBuffer(4, n_agents=2, obs_dim=3)
    block = _block(0, 2)
    with pytest.raises(KeyError, match="missing"):
        buffer.add(**{k: v for k, v in block.items() if k != "terminal"})
    block["rewards"] = block["rewards"][:, :1]
    with pytest.raises(ValueError, match="rewards"):
        buffer.add(**block)
    with pytest.raises(ValueError, match="empty"):
        buffer.sample(1, np.random.default_rng(0))
