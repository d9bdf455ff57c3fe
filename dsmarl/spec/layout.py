"""Where each quantity sits in an agent's observation vector.

The paper's safety metrics read the local observation only (§II.A), so the environment, which
writes observations, and the shield, which reads them, must agree on one layout.  It lives here,
in the bottom layer, so that neither has to import the other.

Agent i's observation, in order:

    target   (2)            p_target - p_i
    others   (2 * (n-1))    p_j - p_i for every other agent j, in increasing j
    rays     (n_rays)       rangefinder distances, ray k at world angle 2*pi*k/n_rays
    velocity (2)            v_i
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class ObservationLayout:
    n_agents: int
    n_rays: int
    ray_directions: np.ndarray = field(repr=False, compare=False)  # (n_rays, 2) unit vectors

    @classmethod
    def for_task(cls, n_agents: int, n_rays: int) -> ObservationLayout:
        angles = 2.0 * np.pi * np.arange(n_rays) / n_rays
        directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        directions.setflags(write=False)
        return cls(n_agents, n_rays, directions)

    @property
    def target(self) -> slice:
        return slice(0, 2)

    @property
    def others(self) -> slice:
        return slice(2, 2 + 2 * (self.n_agents - 1))

    @property
    def rays(self) -> slice:
        start = 2 + 2 * (self.n_agents - 1)
        return slice(start, start + self.n_rays)

    @property
    def velocity(self) -> slice:
        start = self.rays.stop
        return slice(start, start + 2)

    @property
    def obs_dim(self) -> int:
        return self.velocity.stop
