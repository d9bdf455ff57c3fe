"""`learner:` MADDPG / MATD3 hyperparameters (design §6)."""

from __future__ import annotations

import warnings
from typing import Annotated, Literal

from pydantic import Field, PositiveInt, Strict, StrictInt, model_validator

from dsmarl.spec.base import SpecModel
from dsmarl.spec.errors import located


class NoiseSpec(SpecModel):
    """Gaussian exploration noise whose scale decays linearly over training; what it decays over
    is an open choice (design §12)."""

    sigma_start: float = Field(0.3, ge=0, description="Noise standard deviation at episode 0.")
    sigma_end: float = Field(0.05, ge=0, description="Noise standard deviation after the decay.")
    decay_episodes: StrictInt = Field(
        20_000,
        ge=1,
        description="Training episodes over which sigma decays linearly (scaled by --episodes-scale).",
    )
    decay_unit: Literal["episodes", "transitions"] = Field(
        "episodes",
        description=(
            "What the decay counts: finished episodes (decay_episodes), or environment "
            "transitions (decay_transitions); DS's terminated episodes are short, so per "
            "episode its noise is gone after fewer update rounds than plain MADDPG's."
        ),
    )
    decay_transitions: StrictInt = Field(
        1_500_000,
        ge=1,
        description=(
            "Transitions over which sigma decays when decay_unit is transitions (scaled by "
            "--episodes-scale); 1.5M is what plain MADDPG makes in its first 20,000 episodes "
            "at the paper's budget (1.41-1.55M, seeds 0-2)."
        ),
    )


class LearnerSpec(SpecModel):
    """MATD3 with MADDPG as its special case (one critic, no target smoothing, no policy delay)."""

    algorithm: Literal["maddpg", "matd3"] = Field(
        "maddpg", description="maddpg (Lowe et al. 2017) or matd3 (Ackermann et al. 2019)."
    )
    actor_lr: float = Field(1e-3, gt=0, description="Adam learning rate of the actors.")
    critic_lr: float = Field(1e-3, gt=0, description="Adam learning rate of the critics.")
    gamma: float = Field(0.95, gt=0, le=1, description="Discount factor.")
    tau: float = Field(0.01, gt=0, le=1, description="Polyak rate of the target networks.")
    batch_size: StrictInt = Field(1024, ge=1, description="Transitions per gradient step.")
    buffer_size: StrictInt = Field(
        1_000_000, ge=1, description="Replay buffer capacity in transitions."
    )
    hidden_sizes: tuple[Annotated[PositiveInt, Strict()], ...] = Field(
        (64, 64), min_length=1, description="Hidden layer widths of actors and critics."
    )
    grad_clip: float | None = Field(
        0.5, gt=0, description="Gradient-norm clip per network; null disables."
    )
    update_every: StrictInt = Field(
        100, ge=1, description="Environment steps (transitions) between update rounds."
    )
    gradient_steps: StrictInt = Field(1, ge=1, description="Gradient steps per update round.")
    warmup: StrictInt = Field(
        10_000, ge=0, description="Transitions in the buffer before the first update round."
    )
    noise: NoiseSpec = Field(default_factory=NoiseSpec, description="Exploration noise schedule.")
    twin_critics: bool | None = Field(
        None, description="Two critics and the minimum of their targets; null: true for matd3."
    )
    policy_delay: StrictInt | None = Field(
        None, ge=1, description="Critic steps per actor step; null: 2 for matd3, 1 for maddpg."
    )
    target_noise: float | None = Field(
        None, ge=0, description="Target policy smoothing sigma; null: 0.2 for matd3, 0 for maddpg."
    )
    target_noise_clip: float = Field(
        0.5, ge=0, description="Clip of the target policy smoothing noise."
    )
    actor_preactivation_penalty: float = Field(
        0.0,
        ge=0,
        description=(
            "Weight of mean(pre-tanh output^2) added to each actor's loss (openai/maddpg uses "
            "1e-3); 0 disables it."
        ),
    )
    device: Literal["cpu", "cuda"] | None = Field(
        None,
        description=(
            "Deprecated and ignored: the device is chosen when a run starts (`--device` on "
            "train, eval, render and reproduce), and is no part of an experiment; a spec that "
            "names one is read with a notice."
        ),
    )

    @model_validator(mode="after")
    def _fill_algorithm_defaults(self) -> LearnerSpec:
        matd3 = self.algorithm == "matd3"
        defaults = {
            "twin_critics": matd3,
            "policy_delay": 2 if matd3 else 1,
            "target_noise": 0.2 if matd3 else 0.0,
        }
        for name, value in defaults.items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)
        return self

    @model_validator(mode="after")
    def _buffer_holds_a_batch(self) -> LearnerSpec:
        needed = max(self.warmup, self.batch_size)
        if self.buffer_size < needed:
            raise located(
                ("buffer_size",),
                f"buffer_size ({self.buffer_size}) must be >= max(warmup, batch_size) = {needed}, "
                "or no update round would ever run",
            )
        return self

    @model_validator(mode="after")
    def _device_is_chosen_at_run_time(self) -> LearnerSpec:
        if self.device is not None:
            warnings.warn(
                f"learner.device ({self.device}) is read and ignored: the device is chosen when "
                "a run starts (--device, cpu by default)",
                SpecDeprecationWarning,
                stacklevel=2,
            )
        return self


class SpecDeprecationWarning(UserWarning):
    """A spec field that is read but no longer used (shown once per process)."""
