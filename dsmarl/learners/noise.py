"""Gaussian exploration noise whose scale decays linearly with finished training episodes."""

from __future__ import annotations

import numpy as np

from dsmarl.spec.learner import NoiseSpec


def exploration_sigma(noise: NoiseSpec, episodes_done: int, transitions_done: int = 0) -> float:
    """sigma after `episodes_done` finished episodes (or `transitions_done` transitions, by
    noise.decay_unit): linear from sigma_start to sigma_end."""
    if noise.decay_unit == "transitions":
        progress = min(max(transitions_done, 0) / noise.decay_transitions, 1.0)
    else:
        progress = min(max(episodes_done, 0) / noise.decay_episodes, 1.0)
    return noise.sigma_start + progress * (noise.sigma_end - noise.sigma_start)


def add_gaussian_noise(
    actions: np.ndarray,
    sigma: float,
    rng: np.random.Generator,
    low: np.ndarray,
    high: np.ndarray,
) -> np.ndarray:
    """actions + N(0, sigma^2) per component, clipped to [low, high]; sigma 0 draws nothing.

    Not drawing at sigma 0 keeps greedy evaluation from advancing the training noise stream.
    """
    if sigma > 0:
        actions = actions + sigma * rng.standard_normal(actions.shape, dtype=actions.dtype)
    return np.clip(actions, low, high)
