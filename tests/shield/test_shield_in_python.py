"""ShieldedParallelEnv built in Python from plain callables and numbers over an environment one
holds (the keep-out task of examples/keepout: its own event `zone`, a 3-D force): a ParallelEnv,
the very trajectory the YAML-built shield gives, and the wrapped environment's infos kept."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pettingzoo")
from pettingzoo.test import parallel_api_test

from dsmarl.shield import Category, ShieldedParallelEnv
from dsmarl.spec import load_spec
from dsmarl.spec.plugins import import_file

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "keepout"
SPEC = EXAMPLE / "ds-maddpg-keepout.yaml"
keepout = import_file(EXAMPLE / "keepout.py")  # the module the spec's plugin entry imports

TASK = {
    "observation": {"velocity": (0, 3), "position": (3, 6), "zone": (6, 9), "target": (9, 12)},
    "constants": {"zone_radius": 0.5, "target_radius": 0.4},
    "motion": {"dt": 0.1, "damping": 0.25, "sensitivity": 3.0, "mass": 1.0, "max_speed": 1.0},
}


def raw_env() -> keepout.KeepOutEnv:
    return keepout.KeepOutEnv(n_agents=4, dims=3, max_steps=60, zone_radius=0.5)


def in_python(**changes) -> ShieldedParallelEnv:
    """The shield of ds-maddpg-keepout.yaml, written in Python."""
    arguments = {
        "categories": [
            Category("zone", keepout.zone_clearance, threshold=0.1, delta=0.02, minimum=0.0)
        ],
        "backup": keepout.zone_escape,
        "outcomes": keepout.keepout_outcomes,
        "window": 50,
        **TASK,
        **changes,
    }
    return ShieldedParallelEnv(raw_env(), **arguments)


def towards_the_zone(steps: int, seed: int) -> list[dict[str, np.ndarray]]:
    """Actions that push every agent through the origin, with noise: the shield has work."""
    rng = np.random.default_rng(seed)
    agents = [f"agent_{i}" for i in range(4)]
    push = np.array([1.0, 0.0, 0.0])
    return [{a: np.clip(push + rng.normal(0, 0.5, 3), -1, 1) for a in agents} for _ in range(steps)]


@pytest.mark.parametrize("mode", ["intervene", "terminate"])
def test_a_shield_built_in_python_passes_pettingzoos_parallel_api_test(mode):
    parallel_api_test(in_python(mode=mode), num_cycles=200)


def test_it_gives_the_trajectory_of_the_yaml_built_shield(tmp_path):
    from_yaml = ShieldedParallelEnv(raw_env(), load_spec(SPEC), adapt=True)
    from_python = in_python(adapt=True, band=(0.02, 0.04))  # the spec's intervene band
    overridden = 0
    for episode in range(60):
        assert from_python.reset(seed=episode)[0].keys() == from_yaml.reset(seed=episode)[0].keys()
        for actions in towards_the_zone(60, seed=episode):
            a = from_python.step(actions)
            b = from_yaml.step(actions)
            for one, other in zip(a, b, strict=True):
                assert one.keys() == other.keys()
                for agent in one:
                    assert np.array_equal(one[agent], other[agent]) or one[agent] == other[agent]
            overridden += sum(info["shield_overridden"] for info in a[4].values())
            if not from_python.agents:
                break
    assert overridden > 0
    assert len(from_python.updates) == len(from_yaml.updates) == 1  # a window of 50 closed
    assert from_python.thresholds == from_yaml.thresholds


def test_terminate_mode_keeps_the_wrapped_environments_infos():
    env = in_python(mode="terminate")
    env.reset(seed=0)
    for actions in towards_the_zone(60, seed=0):
        *_, infos = env.step(actions)
        if not env.agents:
            break
    assert all(info["shield_terminated"] for info in infos.values())
    assert any(info["shield_unsafe_zone"] for info in infos.values())  # what ended it
    # the environment's own, from the step the actions were proposed at
    assert all("in_zone" in info for info in infos.values())


def test_a_backup_of_the_wrong_size_and_a_spec_with_parts_are_refused():
    def planar_backup(observations, context, settings):
        return np.zeros((*observations.shape[:2], 2))

    env = in_python(
        backup=planar_backup, categories=[Category("zone", keepout.zone_clearance, 9.0)]
    )
    env.reset(seed=0)
    with pytest.raises(
        ValueError, match=r"backup policy 'planar_backup' returned actions of shape \(1, 4, 2\)"
    ):
        env.step(towards_the_zone(1, seed=0)[0])
    with pytest.raises(ValueError, match="not both"):
        ShieldedParallelEnv(raw_env(), SPEC, backup=keepout.zone_escape)
    with pytest.raises(ValueError, match="outcomes="):
        in_python(outcomes=None, adapt=True, band=(0.03, 0.06))
