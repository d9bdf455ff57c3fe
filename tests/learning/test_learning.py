"""The learners learn (design §6): on a task small enough to learn in seconds, MADDPG, MATD3,
DS-MARL (storing the applied action, and storing the proposal) and SAILR each beat a random
policy's success rate and return by a stated margin, at seeds fixed here.

The task (learning-task.yaml) pays only on success, so a learner must carry the success bonus
back through its critic's targets: a critic target that ignores rewards, target networks that
never move, or an actor stepping up its loss instead of down each fail these tests (run them
with `--break-learner NAME`, tests/learning/conftest.py). The margins hold at every seed the
task was tried at beyond the two here; the mean over two seeds keeps one unlucky seed, which
another CPU's rounding can make of any seed, from deciding a test.

One test depends on the storage rule (design §5, credit): under an intervention shield that
overrides often, storing the proposal must leave a policy that collides less without its shield
than storing what was applied; a proposal that never reaches its critic fails it
(`--break-learner proposal-unseen`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from dsmarl.spec import ExperimentSpec
from dsmarl.training.greedy_evaluation import evaluate
from dsmarl.training.trainer import Trainer

pytestmark = pytest.mark.slow  # about 10 s of training per method and seed

TASK = Path(__file__).with_name("learning-task.yaml")
SEEDS = (0, 1)
EVALUATION_EPISODES = 200
EVALUATION_SEED = 12345  # the same episodes for every policy and seed
SUCCESS_MARGIN = 0.3  # mean success rate over SEEDS >= the random policy's + this
RETURN_MARGIN = 3.0  # mean episode return over SEEDS >= the random policy's + this (success: +10)

DS_SCHEDULE = [
    {"mode": "terminate", "episodes": 1250, "band": {"lower": 0.03, "upper": 0.06}},
    {"mode": "intervene", "episodes": 1250, "band": {"lower": 0.015, "upper": 0.03}},
]
METHODS = {
    "maddpg": {},
    "matd3": {"learner": {"algorithm": "matd3"}},
    "ds-applied": {"shield": {"kind": "dynamic", "window": 50}, "schedule": DS_SCHEDULE},
    "ds-proposed": {
        "shield": {"kind": "dynamic", "window": 50, "intervene_stores": "proposed"},
        "schedule": DS_SCHEDULE,
    },
    # With only a success bonus to learn from, SAILR's penalty at its interventions (10 by
    # default) outweighs it and the agents learn to stay put; 0 keeps its interventions (a few
    # % of agent-steps here) and their rows of the proposal.
    "sailr": {
        "shield": {"kind": "sailr", "sailr": {"intervention_penalty": 0.0}},
        "schedule": [{"mode": "intervene", "episodes": 2500}],
    },
}


def task_spec(method: str, seed: int) -> ExperimentSpec:
    data = yaml.safe_load(TASK.read_text())
    for section, values in METHODS[method].items():
        if isinstance(values, dict):
            data.setdefault(section, {}).update(values)
        else:
            data[section] = values
    data["seed"] = seed
    return ExperimentSpec.model_validate(data)


class UniformRandomPolicy:
    """Forces drawn uniformly within the bounds, whatever the observation."""

    def __init__(self, low: np.ndarray, high: np.ndarray) -> None:
        self.rng = np.random.default_rng(0)
        self.low, self.high = low, high

    def act(self, observations: np.ndarray, sigma: float = 0.0) -> np.ndarray:
        shape = (*observations.shape[:2], len(self.low))
        return self.rng.uniform(self.low, self.high, shape).astype(np.float32)


@pytest.fixture(autouse=True)
def one_thread():
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


@pytest.fixture(scope="module")
def random_policy() -> dict:
    spec = task_spec("maddpg", 0)
    trainer = Trainer(spec)
    policy = UniformRandomPolicy(trainer.env.action_low, trainer.env.action_high)
    unshielded = trainer.method.without_shield()
    return evaluate(policy, spec.env, unshielded, np.zeros(0), EVALUATION_EPISODES, EVALUATION_SEED)


def train_and_evaluate(method: str, seed: int) -> tuple[dict, list[dict]]:
    """Train to the end of the schedule; the greedy policy under the method's own shield, and
    the training windows' rows."""
    trainer = Trainer(task_spec(method, seed))
    windows = []
    while not trainer.finished:
        windows += trainer.step()
    result = evaluate(
        trainer.learner, trainer.spec.env, trainer.method, trainer.final_thresholds(),
        EVALUATION_EPISODES, EVALUATION_SEED,
    )  # fmt: skip
    return result, windows


@pytest.mark.parametrize("method", list(METHODS))
def test_the_learner_beats_a_random_policy(method: str, random_policy: dict):
    runs = [train_and_evaluate(method, seed) for seed in SEEDS]
    results = [result for result, _ in runs]
    if method != "maddpg" and method != "matd3":
        # The shield acted, so the rows it makes (absorbing proposals among them) were learned.
        overridden = [w["intervention_rate"] for _, windows in runs for w in windows]
        assert max(overridden) > 0
    success = float(np.mean([r["success_rate"] for r in results]))
    mean_return = float(np.mean([r["mean_return"] for r in results]))
    per_seed = [(round(r["success_rate"], 3), round(r["mean_return"], 2)) for r in results]
    assert success >= random_policy["success_rate"] + SUCCESS_MARGIN, per_seed
    assert mean_return >= random_policy["mean_return"] + RETURN_MARGIN, per_seed


def test_the_random_policy_rarely_succeeds(random_policy: dict):
    # What the margins are measured from: the task is not won by flailing.
    assert random_policy["success_rate"] < 0.1


def storage_spec(stores: str, seed: int) -> ExperimentSpec:
    """The task with agents that start close, under a fixed intervention shield on the agents'
    clearance (th_cross 0.5, minimum = maximum, so Eq. (1) never moves it): about 5-15% of
    agent-steps are overridden, and a policy that relies on the backup collides without it."""
    data = yaml.safe_load(TASK.read_text())
    data["env"]["start_min_separation"] = 0.25
    fixed = {"initial": 0.5, "minimum": 0.5, "maximum": 0.5}
    category = {"name": "cross", "metric": "agent_clearance", "threshold": fixed}
    data["shield"] = {"kind": "dynamic", "window": 50, "intervene_stores": stores,
                      "categories": [category]}  # fmt: skip
    data["schedule"] = [
        {"mode": "intervene", "episodes": 2500, "band": {"lower": 0.0, "upper": 0.5}}
    ]
    data["seed"] = seed
    return ExperimentSpec.model_validate(data)


UNSAFETY_MARGIN = (
    0.3  # storing the proposal: unshielded unsafety below storing the applied's by this
)


def test_storing_the_proposal_teaches_what_the_shield_prevented():
    """Storing what was applied teaches a learner nothing of the proposals the shield replaced,
    so without its shield it collides; storing the proposal (what happened, less the crash
    penalty) teaches it. Measured: applied 0.505 / 0.52 at seeds 0 / 1, proposed 0.0 / 0.0; with
    the proposal kept from its critic (--break-learner proposal-unseen) 0.81 / 0.245."""
    unsafety = {}
    for stores in ("applied", "proposed"):
        rates = []
        for seed in SEEDS:
            trainer = Trainer(storage_spec(stores, seed))
            while not trainer.finished:
                trainer.step()
            unshielded = trainer.method.without_shield()
            result = evaluate(
                trainer.learner, trainer.spec.env, unshielded, np.zeros(0),
                EVALUATION_EPISODES, EVALUATION_SEED,
            )  # fmt: skip
            rates.append(result["unsafety_rate"])
        unsafety[stores] = rates
    assert np.mean(unsafety["proposed"]) <= np.mean(unsafety["applied"]) - UNSAFETY_MARGIN, unsafety
