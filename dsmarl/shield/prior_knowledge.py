"""What a safety metric or backup policy may know besides the observation: the layout and the
agent's own motion model (the paper's "simple prior knowledge", §II.A)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from dsmarl.core.layout import Layout, ObservationLayout


@dataclass(frozen=True)
class ShieldContext:
    """Passed to every registered metric and backup policy.

    layout: where target, other agents, rays and velocity sit in an observation (a PettingZoo
        task's: its named slices and constants, dsmarl.core.layout.SliceLayout).
    dt, damping, sensitivity, mass, max_speed: the motion model of design §2 (or the task's).
    action_low, action_high: the action (force) bounds; the environment clips actions to them,
        so metrics clip too before predicting the displacement.
    action_dim: A, the size of an agent's action (force) that metrics and backups receive.
    """

    layout: Layout
    dt: float = 0.1
    damping: float = 0.25
    sensitivity: float = 3.0
    mass: float = 1.0
    max_speed: float = 1.0
    action_low: float = -1.0
    action_high: float = 1.0
    action_dim: int = 2

    @classmethod
    def from_env_spec(cls, env_spec: Any) -> ShieldContext:
        """From an `EnvSpec` (actions bounded to [-max_force, max_force]^2, as the env does), or
        a PettingZoo task's spec, which names its own layout and motion model (design §15)."""
        if getattr(env_spec, "kind", "flocking") != "flocking":
            return cls(**env_spec.shield_context_fields())
        return cls(
            layout=ObservationLayout.for_task(env_spec.n_agents, env_spec.n_rays),
            dt=float(env_spec.dt),
            damping=float(env_spec.damping),
            sensitivity=float(env_spec.sensitivity),
            mass=float(env_spec.mass),
            max_speed=float(env_spec.max_speed),
            action_low=-float(env_spec.max_force),
            action_high=float(env_spec.max_force),
        )
