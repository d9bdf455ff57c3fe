"""The window clock: finished episodes, in the order they finish, cut at every N-th.

A vectorised step finishes a batch of episodes at once, and a batch can straddle a window end.
The trainer's clock cuts each batch for the per-window statistics of metrics.csv and feeds the
same pieces to the threshold controller of Eq. (1), whose own clock (it counts the same episodes
in the same order) closes the same windows, so that a window holds exactly the same N episodes
for both (design §4).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class WindowPiece:
    """Episodes [start, stop) of a batch, all in one window; `closes`: the window ends at stop.

    `episodes`: finished episodes counted in total once this piece is in.
    """

    start: int
    stop: int
    closes: bool
    episodes: int

    @property
    def slice(self) -> slice:
        return slice(self.start, self.stop)


class WindowClock:
    def __init__(self, window: int) -> None:
        if int(window) < 1:
            raise ValueError(f"a window holds at least 1 episode, got {window}")
        self.window = int(window)
        self.filled = 0  # episodes in the open window
        self.episodes = 0  # episodes counted in total

    def cut(self, count: int) -> list[WindowPiece]:
        """Count a batch of `count` finished episodes; return it cut where windows end, in order.

        The pieces cover [0, count); every piece but possibly the last closes its window.
        """
        pieces = []
        start = 0
        while start < count:
            take = min(self.window - self.filled, count - start)
            self.filled = (self.filled + take) % self.window
            self.episodes += take
            pieces.append(WindowPiece(start, start + take, self.filled == 0, self.episodes))
            start += take
        return pieces

    def state_dict(self) -> dict[str, Any]:
        return {"window": self.window, "filled": self.filled, "episodes": self.episodes}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if int(state["window"]) != self.window:
            raise ValueError(f"the saved window is {state['window']} episodes, not {self.window}")
        self.filled = int(state["filled"])
        self.episodes = int(state["episodes"])
