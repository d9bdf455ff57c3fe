"""`pytest tests/learning --break-learner NAME` runs the learning tests with a deliberately
broken learner, to see them fail:

    actor-sign       each actor steps its loss up: the sign of its gradient flipped
    reward-free      the critics' targets ignore the rewards: y = gamma (1 - d) Q'(o', a')
    frozen-targets   the target networks never move from their initial weights
"""

from __future__ import annotations

import pytest
import torch

from dsmarl.learners.matd3 import MATD3
from dsmarl.learners.networks import StackedMLP


def _flipped_actor_losses(original):
    def losses(self, b, x):
        return -original(self, b, x)

    return losses


def _reward_free_targets(original):
    def targets(self, batch):
        b = dict(self._tensors(batch))
        b["rewards"] = torch.zeros_like(b["rewards"])
        return original(self, b)

    return targets


@pytest.fixture(autouse=True)
def broken_learner(request, monkeypatch):
    broken = request.config.getoption("--break-learner")
    if broken == "actor-sign":
        monkeypatch.setattr(MATD3, "_actor_losses", _flipped_actor_losses(MATD3._actor_losses))
    elif broken == "reward-free":
        monkeypatch.setattr(MATD3, "critic_targets", _reward_free_targets(MATD3.critic_targets))
    elif broken == "frozen-targets":
        monkeypatch.setattr(StackedMLP, "soft_update_from", lambda self, source, tau: None)
    yield broken
