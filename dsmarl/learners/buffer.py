"""Replay buffer in preallocated numpy arrays, written in vectorized blocks with wrap-around.

Each row is one environment transition of all n agents:

    obs (n, D)  actions (n, A)  rewards (n,)  next_obs (n, D)  terminal ()  [+ extra fields]

`terminal` is true only for a real end of the episode (crash, success, leaving the arena, shield
termination); the caller stores false on a time-limit truncation so the target bootstraps.
`actions` is the joint action applied; a method whose shield overrides agents adds the per-agent
credit fields (own_actions, absorbed and, where rows enter only some agents' losses, learns: see
dsmarl.learners.matd3).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np


def credit_fields(
    n_agents: int, action_dim: int, *, masked: bool = False
) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """The per-agent fields of rows in which a shield overrode agents (design §5, credit): each
    agent's own action slot and absorption, and with `masked` the loss mask `learns`."""
    fields = {
        "own_actions": ((n_agents, action_dim), np.dtype(np.float32)),
        "absorbed": ((n_agents,), np.dtype(np.bool_)),
    }
    if masked:
        fields["learns"] = ((n_agents,), np.dtype(np.bool_))
    return fields


def stop_fields(n_agents: int, action_dim: int) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Rows stopped in place (a shield termination: the environment never stepped): the flag,
    and the joint action with which the backup acts in the unsafe agents' place there."""
    return {
        "stopped": ((), np.dtype(np.bool_)),
        "stop_actions": ((n_agents, action_dim), np.dtype(np.float32)),
    }


def cost_fields(n_agents: int, action_dim: int) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """What SAILR's cost critic learns from besides (o, a, o', terminal): each agent's cost and
    the backup's actions at o'."""
    return {
        "cost": ((n_agents,), np.dtype(np.float32)),
        "next_backup_actions": ((n_agents, action_dim), np.dtype(np.float32)),
    }


class ReplayBuffer:
    """Fixed-capacity FIFO of transitions; the oldest rows are overwritten once full."""

    def __init__(
        self,
        capacity: int,
        n_agents: int,
        obs_dim: int,
        action_dim: int = 2,
        extra_fields: Mapping[str, tuple[tuple[int, ...], np.dtype]] | None = None,
    ) -> None:
        self.capacity = int(capacity)
        layout: dict[str, tuple[tuple[int, ...], np.dtype]] = {
            "obs": ((n_agents, obs_dim), np.dtype(np.float32)),
            "actions": ((n_agents, action_dim), np.dtype(np.float32)),
            "rewards": ((n_agents,), np.dtype(np.float32)),
            "next_obs": ((n_agents, obs_dim), np.dtype(np.float32)),
            "terminal": ((), np.dtype(np.bool_)),
        }
        for name, (shape, dtype) in (extra_fields or {}).items():
            if name in layout:
                raise ValueError(f"extra field {name!r} clashes with a standard field")
            layout[name] = (tuple(shape), np.dtype(dtype))
        self.layout = layout
        # np.zeros maps untouched pages lazily, so a 1e6-row buffer costs memory only as it fills.
        self.data = {k: np.zeros((self.capacity, *s), dtype=d) for k, (s, d) in layout.items()}
        self.pos = 0  # next row to write
        self.size = 0  # filled rows

    def __len__(self) -> int:
        return self.size

    def add(self, **fields: np.ndarray) -> None:
        """Store a block of B transitions: every field of the layout, each with leading dim B."""
        missing = self.layout.keys() - fields.keys()
        unknown = fields.keys() - self.layout.keys()
        if missing or unknown:
            raise KeyError(f"fields missing {sorted(missing)}, unknown {sorted(unknown)}")
        count = len(fields["obs"])
        for name, value in fields.items():
            expected = (count, *self.layout[name][0])
            if np.shape(value) != expected:
                raise ValueError(f"field {name!r} has shape {np.shape(value)}, expected {expected}")
        if count == 0:
            return
        # Only the newest `capacity` rows of a block larger than the buffer survive; they land where
        # writing the whole block row by row would have left them.
        kept = min(count, self.capacity)
        rows = (self.pos + count - kept + np.arange(kept)) % self.capacity
        for name, value in fields.items():
            self.data[name][rows] = np.asarray(value)[count - kept :]
        self.pos = (self.pos + count) % self.capacity
        self.size = min(self.size + count, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """batch_size rows drawn uniformly with replacement from the filled part."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = rng.integers(0, self.size, size=batch_size)
        return {name: array[idx] for name, array in self.data.items()}

    def state_dict(self) -> dict[str, object]:
        """Exact contents: only the filled rows are saved (copies, safe to pickle or np.savez)."""
        return {
            "capacity": self.capacity,
            "pos": self.pos,
            "size": self.size,
            "data": {k: v[: self.size].copy() for k, v in self.data.items()},
        }

    def load_state_dict(self, state: Mapping[str, object]) -> None:
        if state["capacity"] != self.capacity:
            raise ValueError(f"buffer capacity {state['capacity']} != {self.capacity}")
        data = state["data"]
        if set(data) != set(self.layout):
            raise KeyError(f"buffer fields {sorted(data)} != {sorted(self.layout)}")
        size = int(state["size"])
        for name, array in data.items():
            # Rows past `size` are never sampled, so they are left as they are (not zeroed:
            # touching a 1e6-row buffer would commit its memory for nothing).
            self.data[name][:size] = array
        self.size = size
        self.pos = int(state["pos"])
