"""A GIF of a policy on a PettingZoo task, drawn by the environment's own renderer.

`dsmarl render RUN` for a run on a PettingZoo task (design §15): the environment is built from
the spec's factory with `render_mode="rgb_array"`, and each frame is what its `render()`
returns. The policy speaks forces, as in training; the task's action map writes them in the
environment's encoding.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np


def render_pettingzoo_gif(
    path: str | Path,
    task: Any,
    act: Callable[[np.ndarray], np.ndarray],
    episodes: int = 1,
    seed: int = 0,
    fps: int = 10,
) -> Path:
    """Write a GIF of `episodes` episodes of the task (a `PettingZooEnvSpec`) driven by `act`,
    observations (1, n, D) -> forces (1, n, 2); episode j starts from reset(seed=seed + j)."""
    from PIL import Image

    from dsmarl.spec.pettingzoo_env import resolve_factory

    env = resolve_factory(task.factory)(**{**task.kwargs, "render_mode": "rgb_array"})
    agents = list(task.task.agents)
    to_action = task.action_map_object().to_action
    dtype = env.action_space(agents[0]).dtype
    frames = []
    try:
        for episode in range(episodes):
            observations, _ = env.reset(seed=seed + episode)
            frames.append(_frame(env))
            while env.agents:
                stacked = np.array([[observations[a] for a in agents]], dtype=np.float64)
                actions = to_action(act(stacked))[0].astype(dtype)
                observations, *_ = env.step(dict(zip(agents, actions, strict=True)))
                frames.append(_frame(env))
    finally:
        env.close()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return path


def _frame(env: Any) -> np.ndarray:
    frame = env.render()
    if not isinstance(frame, np.ndarray) or frame.ndim != 3:
        raise ValueError(
            f"{type(env).__name__}.render() with render_mode='rgb_array' returned "
            f"{type(frame).__name__}, not an (H, W, 3) image"
        )
    return frame
