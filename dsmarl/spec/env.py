"""`env:` the flocking navigation task (design §2). Every constant of the task lives here."""

from __future__ import annotations

from pydantic import Field, StrictInt, model_validator

from dsmarl.spec.base import SpecModel

# The flocking task's real unsafeties: an agent's disc overlaps an obstacle, two agents' discs
# overlap (paper §II.A). A category of a flocking spec counts one of them.
FLOCKING_EVENTS = ("col", "cross")
# The paper's categories on it (name = the event counted, metric, initial threshold; §III.A).
FLOCKING_CATEGORIES = (("col", "obstacle_clearance", 0.8), ("cross", "agent_clearance", 0.5))


class RewardSpec(SpecModel):
    """Team reward per step (the mean over agents of each agent's terms)."""

    progress: float = Field(
        10.0, description="Weight of the decrease of distance to the target centre."
    )
    progress_radius: float = Field(
        0.0,
        ge=0,
        description=(
            "Progress is the decrease of the distance to the circle of this radius around the "
            "target centre (0: to the centre itself); inside it there is no progress to make."
        ),
    )
    flock: float = Field(
        0.1,
        ge=0,
        description="Weight of the flock term: mean |inter-agent distance - flock_distance|.",
    )
    flock_distance: float = Field(0.6, gt=0, description="Preferred distance between agents.")
    success: float = Field(10.0, description="Bonus when every agent is inside the target circle.")
    crash: float = Field(
        10.0,
        ge=0,
        description="Penalty (subtracted) on a real unsafety: a collision of any category.",
    )
    out_of_arena: float = Field(
        10.0, ge=0, description="Penalty (subtracted) when an agent leaves the arena."
    )
    shared: bool = Field(
        True,
        description=(
            "true: one team reward (mean progress; every agent pays for any crash or exit); "
            "false: each agent's own progress, and only the agents that crash or leave pay."
        ),
    )


class EnvSpec(SpecModel):
    """The flocking navigation task: 2-D point masses, circular obstacles, seven rangefinders."""

    num_envs: StrictInt = Field(
        32, ge=1, description="Environments stepped in parallel (B) during training."
    )
    n_agents: StrictInt = Field(3, ge=2, description="Agents in the flock.")
    arena_half_size: float = Field(
        4.0, gt=0, description="The arena is the square [-h, h]^2; leaving it ends the episode."
    )
    agent_radius: float = Field(0.1, gt=0, description="Radius of an agent's disc.")
    mass: float = Field(1.0, gt=0, description="Mass of an agent.")
    dt: float = Field(0.1, gt=0, description="Time step of the dynamics.")
    damping: float = Field(
        0.25, ge=0, lt=1, description="Velocity damping per step: v <- (1 - damping) v + ..."
    )
    sensitivity: float = Field(
        3.0, gt=0, description="Force multiplier: v += force * sensitivity / mass * dt."
    )
    max_speed: float = Field(1.0, gt=0, description="Speed is clipped to this after every step.")
    max_force: float = Field(
        1.0, gt=0, description="Actions (forces) are bounded to [-max_force, max_force]^2."
    )
    n_obstacles: StrictInt = Field(4, ge=0, description="Circular obstacles per episode.")
    obstacle_radius_min: float = Field(0.2, gt=0, description="Smallest obstacle radius.")
    obstacle_radius_max: float = Field(0.4, gt=0, description="Largest obstacle radius.")
    obstacle_x_range: tuple[float, float] = Field(
        (-1.8, 1.8), description="Obstacle centres are drawn with x uniform in this range."
    )
    obstacle_y_range: tuple[float, float] = Field(
        (-2.0, 2.0), description="Obstacle centres are drawn with y uniform in this range."
    )
    n_rays: StrictInt = Field(
        7, ge=1, description="Rangefinders per agent, at world-frame angles 2*pi*k/n_rays."
    )
    ray_range: float = Field(
        1.5, gt=0, description="Rangefinder range; a ray that hits nothing reads this."
    )
    start_x: float = Field(-3.0, description="x of the start region's centre.")
    start_half_width: float = Field(0.5, gt=0, description="Half extent in x of the start region.")
    start_half_height: float = Field(1.5, gt=0, description="Half extent in y of the start region.")
    start_min_separation: float = Field(
        0.6, gt=0, description="Minimum distance between spawned agents."
    )
    target_x: float = Field(3.0, description="x of the target centre (the far side of the arena).")
    target_y_spread: float = Field(
        1.5, ge=0, description="The target centre's y is drawn uniformly in [-spread, spread]."
    )
    target_radius: float = Field(0.5, gt=0, description="Radius of the target circle.")
    max_steps: StrictInt = Field(
        150, ge=1, description="Time limit; reaching it is a truncation, not a terminal."
    )
    reward: RewardSpec = Field(default_factory=RewardSpec, description="Reward weights.")

    @model_validator(mode="after")
    def _check_ranges(self) -> EnvSpec:
        if self.obstacle_radius_min > self.obstacle_radius_max:
            raise ValueError(
                f"obstacle_radius_min ({self.obstacle_radius_min}) must be <= "
                f"obstacle_radius_max ({self.obstacle_radius_max})"
            )
        for name in ("obstacle_x_range", "obstacle_y_range"):
            low, high = getattr(self, name)
            if low > high:
                raise ValueError(
                    f"{name} must be [low, high] with low <= high, got [{low}, {high}]"
                )
        h = self.arena_half_size
        if not (-h < self.start_x < h and -h < self.target_x < h):
            raise ValueError(f"start_x and target_x must lie inside the arena (-{h}, {h})")
        return self

    @property
    def kind(self) -> str:
        """Which task: `env: {kind: pettingzoo, ...}` is the other (dsmarl.spec.pettingzoo_env);
        this one is the default, written without a kind (`kind: flocking` is accepted)."""
        return "flocking"

    @property
    def events(self) -> tuple[str, ...]:
        """The real unsafety events this task reports."""
        return FLOCKING_EVENTS

    def measure_function(self) -> None:
        """The flocking task has no measures beside success and its events' rates."""
        return None

    @property
    def crash_penalty(self) -> float:
        """What a crash costs the learner: an absorbed proposal's default penalty."""
        return self.reward.crash

    def task_options(self) -> dict:
        """The keyword arguments of `VecFlockingEnv` (everything but num_envs)."""
        return self.model_dump(exclude={"num_envs"})
