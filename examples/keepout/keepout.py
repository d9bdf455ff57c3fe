"""A task of your own, shielded: point masses that must reach a target without entering a
keep-out zone, in 3-D (three force components per agent). docs/pettingzoo.md walks through it.

Everything the shield needs from the task is here, each function vectorised over B copies and
n agents, under the contract of dsmarl.spec (docs/pettingzoo.md, "The contract"):

    zone_clearance   the safety metric I_zone(o_i, a_i): (B, n, D), (B, n, A) -> (B, n)
    zone_escape      the backup policy: (B, n, D) -> (B, n, A)
    keepout_outcomes the task's real unsafety event `zone` and its success, per step

`KeepOutEnv` is an ordinary PettingZoo ParallelEnv; nothing in it knows about dsmarl.
"""

from __future__ import annotations

import numpy as np
from gymnasium.spaces import Box
from pettingzoo import ParallelEnv

from dsmarl.spec import StepOutcomes, register_backup_policy, register_metric, register_outcomes


# -- the environment ---------------------------------------------------------------------- #
class KeepOutEnv(ParallelEnv):
    """n point masses in dims-D space, from x = -1.5 to a target at x = +1.5, around a ball of
    radius zone_radius at the origin (the keep-out zone).

    Each agent observes [its velocity, its position, zone centre - position, target - position]
    (4 * dims numbers) and applies a force in [-1, 1]^dims:
    v <- (1 - damping) v + force * sensitivity * dt (speed clipped to max_speed), p <- p + v dt.
    Reward: 10 x the step's progress towards the target, -5 inside the zone, +1 at the target.
    """

    metadata = {"name": "keepout_v0", "render_modes": []}  # noqa: RUF012 (PettingZoo's own)

    def __init__(
        self, n_agents: int = 4, dims: int = 3, max_steps: int = 60, zone_radius: float = 0.5
    ) -> None:
        self.dims, self.max_steps, self.zone_radius = int(dims), int(max_steps), zone_radius
        self.dt, self.damping, self.sensitivity, self.max_speed = 0.1, 0.25, 3.0, 1.0
        self.possible_agents = [f"agent_{i}" for i in range(n_agents)]
        self.agents: list[str] = []
        observed = Box(-np.inf, np.inf, (4 * self.dims,), dtype=np.float64)
        force = Box(-1.0, 1.0, (self.dims,), dtype=np.float64)
        self.observation_spaces = {a: observed for a in self.possible_agents}
        self.action_spaces = {a: force for a in self.possible_agents}

    def observation_space(self, agent: str) -> Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> Box:
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        rng = np.random.default_rng(seed)
        n, d = len(self.possible_agents), self.dims
        self.position = rng.uniform(-0.6, 0.6, (n, d))
        self.position[:, 0] = -1.5
        self.target = rng.uniform(-0.6, 0.6, (n, d))
        self.target[:, 0] = 1.5
        self.velocity = np.zeros((n, d))
        self.steps = 0
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {} for a in self.agents}

    def step(self, actions: dict):
        force = np.clip(np.array([actions[a] for a in self.agents], dtype=np.float64), -1, 1)
        self.velocity = (1 - self.damping) * self.velocity + force * self.sensitivity * self.dt
        speed = np.linalg.norm(self.velocity, axis=1, keepdims=True)
        self.velocity *= np.minimum(1.0, self.max_speed / np.maximum(speed, 1e-12))
        before = np.linalg.norm(self.target - self.position, axis=1)
        self.position = self.position + self.velocity * self.dt
        self.steps += 1
        inside = np.linalg.norm(self.position, axis=1) < self.zone_radius
        distance = np.linalg.norm(self.target - self.position, axis=1)
        # progress towards the target, a penalty inside the zone, a bonus at the target
        rewards = 10.0 * (before - distance) - 5.0 * inside + 1.0 * (distance < 0.4)
        done = self.steps >= self.max_steps
        agents = self.agents
        infos = {a: {"in_zone": bool(inside[i])} for i, a in enumerate(agents)}
        if done:
            self.agents = []
        return (
            self._observations(agents),
            {a: float(rewards[i]) for i, a in enumerate(agents)},
            {a: False for a in agents},
            {a: done for a in agents},
            infos,
        )

    def _observations(self, agents: list[str] | None = None) -> dict[str, np.ndarray]:
        rows = np.concatenate(
            [self.velocity, self.position, -self.position, self.target - self.position], axis=1
        )
        return {a: rows[i].copy() for i, a in enumerate(agents or self.agents)}


# -- what the shield knows about the task ------------------------------------------------- #
# --8<-- [start:plugin]
def predicted_position(observations: np.ndarray, actions: np.ndarray, context) -> np.ndarray:
    """Where each agent will be after one step with its action: (B, n, D), (B, n, A) ->
    (B, n, A), from the motion model the context carries (the spec's env.motion)."""
    layout = context.layout
    velocity = observations[..., layout["velocity"]]
    force = np.clip(actions, context.action_low, context.action_high)
    velocity = (1 - context.damping) * velocity + force * context.sensitivity / context.mass * (
        context.dt
    )
    speed = np.linalg.norm(velocity, axis=-1, keepdims=True)
    velocity = velocity * np.minimum(1.0, context.max_speed / np.maximum(speed, 1e-12))
    return observations[..., layout["position"]] + velocity * context.dt


@register_metric("zone_clearance", contact=0.0)  # a distance from the zone's surface
def zone_clearance(observations: np.ndarray, actions: np.ndarray, context) -> np.ndarray:
    """I_zone: the predicted distance from the zone's surface after the step, (B, n)."""
    to_zone = observations[..., context.layout["zone"]]
    centre = observations[..., context.layout["position"]] + to_zone
    after = predicted_position(observations, actions, context)
    return np.linalg.norm(after - centre, axis=-1) - context.layout.constants["zone_radius"]


@register_backup_policy("zone_escape")
def zone_escape(observations: np.ndarray, context, settings) -> np.ndarray:
    """Full force straight away from the zone's centre, (B, n, A)."""
    away = -observations[..., context.layout["zone"]]
    length = np.linalg.norm(away, axis=-1, keepdims=True)
    return context.action_high * away / np.maximum(length, 1e-12)


@register_outcomes("keepout", events=("zone",))
def keepout_outcomes(observations, next_observations, infos, layout) -> StepOutcomes:
    """After one step of B copies: which agents are inside the zone (the event `zone`), and
    whether every agent is within its target's radius (success)."""
    inside = np.linalg.norm(next_observations[..., layout["zone"]], axis=-1)
    to_target = np.linalg.norm(next_observations[..., layout["target"]], axis=-1)
    success = (to_target < layout.constants["target_radius"]).all(axis=-1)
    return StepOutcomes(events={"zone": inside < layout.constants["zone_radius"]}, success=success)


# --8<-- [end:plugin]
