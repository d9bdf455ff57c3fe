"""`pytest tests/learning --break-learner NAME` runs the learning tests with a deliberately
broken learner, to see them fail:

    actor-sign       each actor steps its loss up: the sign of its gradient flipped
    reward-free      the critics' targets ignore the rewards: y = gamma (1 - d) Q'(o', a')
    frozen-targets   the target networks never move from their initial weights
    proposal-unseen  a stored proposal never reaches its critic: the overridden agent's own
                     slot holds the applied (backup's) action, as if it stored what was applied
"""

from __future__ import annotations

import pytest
import torch

from dsmarl.learners.matd3 import MATD3
from dsmarl.learners.networks import StackedMLP
from dsmarl.training import methods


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


def _proposal_unseen(original):
    def with_applied_slot(fields, proposed, overridden, penalty):
        fields = original(fields, proposed, overridden, penalty)
        fields["own_actions"] = fields["actions"]
        return fields

    return with_applied_slot


@pytest.fixture(autouse=True)
def broken_learner(request, monkeypatch):
    broken = request.config.getoption("--break-learner")
    if broken == "actor-sign":
        monkeypatch.setattr(MATD3, "_actor_losses", _flipped_actor_losses(MATD3._actor_losses))
    elif broken == "reward-free":
        monkeypatch.setattr(MATD3, "critic_targets", _reward_free_targets(MATD3.critic_targets))
    elif broken == "frozen-targets":
        monkeypatch.setattr(StackedMLP, "soft_update_from", lambda self, source, tau: None)
    elif broken == "proposal-unseen":
        original = methods.with_penalised_proposals
        monkeypatch.setattr(methods, "with_penalised_proposals", _proposal_unseen(original))
    yield broken
