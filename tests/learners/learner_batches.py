"""Small random batches in the replay buffer's format, shared by the learner tests."""

from __future__ import annotations

import numpy as np
import pytest
import torch


def make_batch(
    rng: np.random.Generator, size: int = 64, n: int = 3, d: int = 5, a: int = 2
) -> dict[str, np.ndarray]:
    return {
        "obs": rng.standard_normal((size, n, d)).astype(np.float32),
        "actions": rng.uniform(-1, 1, (size, n, a)).astype(np.float32),
        "rewards": rng.standard_normal((size, n)).astype(np.float32),
        "next_obs": rng.standard_normal((size, n, d)).astype(np.float32),
        "terminal": rng.random(size) < 0.2,
    }


@pytest.fixture(autouse=True)
def one_thread():
    """Tests are tiny: one torch thread avoids stalls on cores shared with other processes."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)
