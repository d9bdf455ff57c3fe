"""The README's worked example of a user-defined category really works."""

import importlib
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from dsmarl.envs.flocking import VecFlockingEnv, random_policy
from dsmarl.shield import DynamicShield, ShieldContext
from dsmarl.shield.metrics import obstacle_clearance_metric
from dsmarl.spec import load_spec, metrics

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_the_example_spec_loads_its_plugin_and_builds_a_three_category_shield():
    spec = load_spec(EXAMPLES / "ds-maddpg-lookahead.yaml")
    assert [c.name for c in spec.shield.categories] == ["col", "cross", "col-ahead"]
    shield = DynamicShield.from_spec(spec.shield, spec.env)
    env = VecFlockingEnv(16, seed=3)
    observations = env.reset()
    actions = random_policy(np.random.default_rng(0), (16, 3, 2), 1.0)
    values = shield.evaluate(observations, actions)
    assert values.shape == (16, 3, 3)
    decision = shield.apply(observations, actions, np.array([0.8, 0.5, 0.6]), "intervene")
    assert decision.unsafe.shape == (16, 3, 3)


def test_the_lookahead_metric_with_horizon_one_is_the_papers_obstacle_clearance(monkeypatch):
    load_spec(EXAMPLES / "ds-maddpg-lookahead.yaml")  # imports the plugin
    lookahead = metrics.get("obstacle_lookahead")
    monkeypatch.setitem(lookahead.__globals__, "HORIZON", 1)
    env = VecFlockingEnv(32, seed=1)
    observations = env.reset()
    rng = np.random.default_rng(1)
    for _ in range(5):  # some steps, so velocities are not zero
        observations = env.step(random_policy(rng, (32, 3, 2), 1.0)).observations
    actions = rng.uniform(-1.5, 1.5, (32, 3, 2))  # out of bounds too: both clip
    context = ShieldContext.from_env_spec(env.spec)
    np.testing.assert_allclose(
        lookahead(observations, actions, context),
        obstacle_clearance_metric(observations, actions, context),
        atol=1e-12,
    )


def test_the_learning_speed_specs_change_only_the_update_schedule():
    # The README's learning-speed study: 4x the gradient steps at the same FLOPs per transition.
    for name, base in [("maddpg", "maddpg.yaml"), ("ds-maddpg", "ds-maddpg.yaml")]:
        study = load_spec(EXAMPLES / "learning-speed" / f"{name}-batch256-every25.yaml")
        default = load_spec(EXAMPLES.parent / "specs" / "flocking" / base)
        assert (study.learner.batch_size, study.learner.update_every) == (256, 25)
        assert study.learner.batch_size * 100 // study.learner.update_every == 1024
        changed = study.model_copy(update={"name": default.name, "learner": default.learner})
        assert changed == default


def _mpe_example(name: str):
    """examples/NAME.py imported as a module (it needs mpe2)."""
    pytest.importorskip("mpe2")
    sys.path.insert(0, str(EXAMPLES))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(EXAMPLES))


def test_the_simple_spread_example_shields_random_actions():
    example = _mpe_example("shield_simple_spread")
    raw = example.play(example.make_env(), episodes=30)
    shielded = example.play(
        example.ShieldedParallelEnv(example.make_env(), example.SPEC), episodes=30
    )
    assert raw["overridden per agent-step"] == 0.0
    assert shielded["overridden per agent-step"] > 0.0
    # random actions touch in about 30% of episodes; the shield prevents most of those
    assert raw["episodes with a contact"] >= 0.15
    assert shielded["episodes with a contact"] < raw["episodes with a contact"] / 2


def test_the_keepout_example_shields_in_python_what_enters_the_zone():
    """examples/keepout/shield_keepout.py: the shield built in Python, no spec."""
    pytest.importorskip("pettingzoo")
    spec = importlib.util.spec_from_file_location(
        "shield_keepout", EXAMPLES / "keepout" / "shield_keepout.py"
    )
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    raw = example.play(example.KeepOutEnv(n_agents=4, dims=3), episodes=20)
    shielded = example.play(example.shielded_env(), episodes=20)
    assert raw == {"episodes with a zone entry": 1.0, "overridden per agent-step": 0.0}
    assert shielded["episodes with a zone entry"] <= 0.1
    assert shielded["overridden per agent-step"] > 0.0
