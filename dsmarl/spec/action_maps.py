"""How the learners' and the shield's actions map onto a PettingZoo environment's, and back
(design §15).

The learners act, and the shield judges and replaces, in a task's *force* space: A numbers per
agent in [-force_bound, force_bound]^A (A = 2 for a planar force (fx, fy), from which a safety
metric predicts an agent's motion).  An environment has its own action encoding (MPE's
continuous actions are five non-negative numbers for a 2-D force, for example), so a PettingZoo
task names an `ActionMap`, registered in `dsmarl.core.registry.action_maps`:

    to_force(actions (..., *action_shape))  -> forces (..., A) float64, the force the environment
                                               applies for those actions (its clipping included)
    to_action(forces (..., A))              -> actions (..., *action_shape) float64, one encoding
                                               of each force (clipped to the force bounds first)

`to_force(to_action(f)) == clip(f)` must hold exactly; `to_action(to_force(a))` is the map's
canonical encoding of a's force, which need not be `a` itself.

The built-in map `force` is the identity, for an environment whose action is the force itself
in Box(-1, 1, (A,)) for any A (the flocking task's PettingZoo adapter, A = 2, for one).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from dsmarl.core.registry import action_maps

__all__ = ["ActionMap", "identity_force_map"]


@dataclass(frozen=True)
class ActionMap:
    """A force <-> action conversion for an action space Box(low, high, action_shape).

    action_shape None: the action is the force itself, of any 1-D shape (A = its size);
    force_dim None: A is the action's size.
    """

    action_shape: tuple[int, ...] | None
    low: float  # the action space's bounds this map is written for (checked at validation)
    high: float
    force_bound: float  # forces lie in [-force_bound, force_bound]^A
    to_action: Callable[[np.ndarray], np.ndarray]
    to_force: Callable[[np.ndarray], np.ndarray]
    force_dim: int | None = None

    def force_dim_for(self, action_shape: tuple[int, ...]) -> int:
        """A, the size of the force this map gives actions of `action_shape`."""
        return int(np.prod(action_shape)) if self.force_dim is None else int(self.force_dim)

    def mismatch(self, space: Any) -> str | None:
        """Why this map cannot drive a gymnasium Box `space`, or None when it can."""
        shape = tuple(space.shape)
        if self.action_shape is not None and shape != self.action_shape:
            return f"it is written for actions of shape {self.action_shape}, the space has {shape}"
        low, high = (
            np.asarray(space.low, dtype=np.float64),
            np.asarray(space.high, dtype=np.float64),
        )
        if not (np.all(low == self.low) and np.all(high == self.high)):
            return (
                f"it is written for actions in [{self.low}, {self.high}], the space has "
                f"[{low.min()}, {high.max()}]"
            )
        return None


def _clip_force(forces: np.ndarray, bound: float) -> np.ndarray:
    return np.clip(np.asarray(forces, dtype=np.float64), -bound, bound)


identity_force_map = ActionMap(
    action_shape=None,
    low=-1.0,
    high=1.0,
    force_bound=1.0,
    to_action=lambda forces: _clip_force(forces, 1.0),
    to_force=lambda actions: _clip_force(actions, 1.0),
)
action_maps.register_builtin("force")(identity_force_map)
