"""What a learner is set up with: its torch device, and its random streams from the run seed."""

from __future__ import annotations

import numpy as np
import torch

from dsmarl.learners.errors import DeviceError


def resolve_device(name: str) -> torch.device:
    """The torch device `name` (cpu, cuda, cuda:N), or DeviceError if this machine has none."""
    try:
        device = torch.device(name)
    except RuntimeError:
        raise DeviceError(f"--device {name!r}: expected cpu, cuda or cuda:N") from None
    if device.type not in ("cpu", "cuda"):
        raise DeviceError(f"--device {name!r}: expected cpu, cuda or cuda:N")
    if device.type == "cuda" and not torch.cuda.is_available():
        raise DeviceError(
            f"--device {name}: torch sees no CUDA device here (torch {torch.__version__}, built "
            f"with CUDA {torch.version.cuda}); use --device cpu"
        )
    return device


def learner_seeds(seed: int) -> tuple[int, int, np.random.Generator]:
    """Independent streams from one run seed: weight init, target smoothing, exploration."""
    init, smoothing, explore = np.random.SeedSequence(seed).spawn(3)
    return (
        int(init.generate_state(1, np.uint64)[0] >> 1),
        int(smoothing.generate_state(1, np.uint64)[0] >> 1),
        np.random.default_rng(explore),
    )
