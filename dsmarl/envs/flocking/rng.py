"""Per-environment random streams (splitmix64), advanced inside numba kernels.

numba's `np.random` keeps one global state per thread, so what environment k draws would depend on
which thread ran it and on B.  Each environment instead owns one 64-bit splitmix64 state in a
(B,) uint64 array; environment k's state is derived from (seed, k) alone with numpy's
SeedSequence, so environment k behaves the same whatever B is.  splitmix64 passes BigCrush and needs
one word of state, which keeps checkpoints small.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_INV_2_53 = 1.0 / 9007199254740992.0


def stream_states(seed: int, first: int, count: int) -> np.ndarray:
    """Initial states of the streams of environments first .. first + count - 1 for `seed`."""
    states = np.empty(count, dtype=np.uint64)
    for offset in range(count):
        # spawn_key=(k,) is what SeedSequence(seed).spawn() gives child k: independent of B.
        sequence = np.random.SeedSequence(int(seed), spawn_key=(first + offset,))
        states[offset] = sequence.generate_state(1, dtype=np.uint64)[0]
    return states


@njit(cache=True)
def next_u64(states: np.ndarray, k: int) -> np.uint64:
    z = states[k] + _GOLDEN
    states[k] = z
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit(cache=True)
def uniform(states: np.ndarray, k: int, low: float, high: float) -> float:
    """A float uniform in [low, high) from stream k (53 random bits)."""
    unit = np.float64(next_u64(states, k) >> _S11) * _INV_2_53
    return low + (high - low) * unit
