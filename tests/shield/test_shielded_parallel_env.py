"""ShieldedParallelEnv (design §15): a PettingZoo ParallelEnv that shields MPE's simple_spread
with specs/mpe-spread/ds-maddpg.yaml; the trajectory differs from the raw one exactly where the
shield acts; terminate mode; Eq. (1) over the episodes it sees."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dsmarl.envs.mpe import spread
from dsmarl.shield import ShieldedParallelEnv, ThresholdController
from dsmarl.spec import load_spec

pytest.importorskip("mpe2")
from mpe2 import simple_spread_v4
from pettingzoo.test import parallel_api_test

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "specs" / "mpe-spread" / "ds-maddpg.yaml"


@pytest.fixture(scope="module")
def spec():
    return load_spec(SPEC)


def raw_env(max_cycles: int = 25):
    return simple_spread_v4.parallel_env(N=3, max_cycles=max_cycles, continuous_actions=True)


def stack(obs: dict, agents) -> np.ndarray:
    return np.stack([obs[a] for a in agents]).astype(np.float64)[None]


def random_plan(steps: int, seed: int) -> list[dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    agents = ("agent_0", "agent_1", "agent_2")
    return [{a: rng.uniform(0, 1, 5).astype(np.float32) for a in agents} for _ in range(steps)]


@pytest.mark.parametrize("mode", ["intervene", "terminate"])
def test_passes_pettingzoos_parallel_api_test(mode):
    parallel_api_test(ShieldedParallelEnv(raw_env(), str(SPEC), mode=mode), num_cycles=1000)


def test_the_trajectory_differs_from_the_raw_one_exactly_where_the_shield_acts(spec):
    shield = ShieldedParallelEnv(raw_env(), spec)
    context, threshold = shield.shield.context, shield.thresholds["cross"]
    agents = shield.possible_agents
    acted = 0
    for episode in range(6):
        raw = raw_env()
        raw.reset(seed=episode)
        obs, _ = shield.reset(seed=episode)
        diverged = False
        for actions in random_plan(25, seed=episode):
            proposed = spread.action_to_force(np.stack([actions[a] for a in agents])[None])
            unsafe = spread.agent_clearance(stack(obs, agents), proposed, context)[0] <= threshold
            obs, rewards, _, _, infos = shield.step(actions)
            raw_obs, raw_rewards, _, _, _ = raw.step(actions)
            assert [infos[a]["shield_overridden"] for a in agents] == unsafe.tolist()
            assert [infos[a]["shield_unsafe_cross"] for a in agents] == unsafe.tolist()
            assert not any(infos[a]["shield_terminated"] for a in agents)
            if not diverged and not unsafe.any():
                # no override so far: the very same actions reached the same environment
                for a in agents:
                    np.testing.assert_array_equal(obs[a], raw_obs[a])
                assert rewards == raw_rewards
                continue
            if not diverged:
                # the first override: the overridden agents' velocities differ at once (MPE moves
                # with the velocity from before the force, so the positions differ a step later)
                acted += 1
                diverged = True
                for i, a in enumerate(agents):
                    same = np.array_equal(obs[a][0:2], raw_obs[a][0:2])
                    assert same == (not unsafe[i]), (episode, a)
                    np.testing.assert_array_equal(obs[a][2:], raw_obs[a][2:])
    assert acted >= 3  # the spec's initial threshold (0.5) acts in most episodes


def test_an_override_applies_the_backup_in_mpes_encoding(spec):
    shield = ShieldedParallelEnv(raw_env(), spec)
    agents = shield.possible_agents
    applied = {}
    step = shield.env.step

    def recording(actions):
        applied.update(actions)
        return step(actions)

    shield.env.step = recording
    obs, _ = shield.reset(seed=4)
    for actions in random_plan(25, seed=4):
        before = stack(obs, agents)
        obs, _, _, _, infos = shield.step(actions)
        backup = spread.force_to_action(
            spread.repulsive_field(before, shield.shield.context, spec.shield.backup)
        )
        for i, a in enumerate(agents):
            if infos[a]["shield_overridden"]:
                np.testing.assert_array_equal(applied[a], backup[0, i].astype(np.float32))
                assert applied[a].dtype == np.float32
            else:
                assert applied[a] is actions[a]


def test_no_override_below_every_clearance_leaves_the_trajectory_bit_for_bit(spec):
    shield = ShieldedParallelEnv(raw_env(), spec, thresholds={"cross": -10.0})
    raw = raw_env()
    for episode in range(2):
        obs, _ = shield.reset(seed=episode)
        raw.reset(seed=episode)
        for actions in random_plan(25, seed=10 + episode):
            obs, rewards, terminations, truncations, infos = shield.step(actions)
            expected = raw.step(actions)
            for a in shield.possible_agents:
                np.testing.assert_array_equal(obs[a], expected[0][a])
                assert not infos[a]["shield_overridden"]
            assert (rewards, terminations, truncations) == expected[1:4]


def test_terminate_mode_ends_the_episode_before_the_unsafe_actions(spec):
    shield = ShieldedParallelEnv(raw_env(), spec, mode="terminate")
    agents = shield.possible_agents
    context, threshold = shield.shield.context, shield.thresholds["cross"]
    obs, _ = shield.reset(seed=1)
    for actions in random_plan(25, seed=1):
        proposed = spread.action_to_force(np.stack([actions[a] for a in agents])[None])
        unsafe = spread.agent_clearance(stack(obs, agents), proposed, context)[0] <= threshold
        positions = np.array([a.state.p_pos for a in shield.unwrapped.world.agents])
        next_obs, rewards, terminations, truncations, infos = shield.step(actions)
        if unsafe.any():
            assert all(terminations.values()) and not any(truncations.values())
            assert all(infos[a]["shield_terminated"] for a in agents)
            assert rewards == {a: -spec.shield.termination_penalty for a in agents}
            for a in agents:  # the observations the refused actions were proposed from
                np.testing.assert_array_equal(next_obs[a], obs[a])
            after = np.array([a.state.p_pos for a in shield.unwrapped.world.agents])
            np.testing.assert_array_equal(after, positions)  # the world did not move
            assert shield.agents == []
            return
        obs = next_obs
    pytest.fail("the initial threshold never terminated the episode")


def test_adapting_thresholds_follow_eq_1_over_the_episodes_it_sees(spec):
    small = spec.model_copy(update={"shield": spec.shield.model_copy(update={"window": 2})})
    shield = ShieldedParallelEnv(raw_env(max_cycles=6), small, adapt=True, band=(0.2, 0.6))
    agents = shield.possible_agents
    flags = []
    for episode in range(8):
        obs, _ = shield.reset(seed=episode)
        began = False
        for actions in random_plan(6, seed=episode):
            before = stack(obs, agents)
            obs, *_ = shield.step(actions)
            outcome = spread.spread_outcomes(before, stack(obs, agents), None, small.env.layout())
            began |= bool(outcome.events["cross"].any())
        flags.append([began])
    reference = ThresholdController.from_spec(small.shield, small.threshold_floors())
    reference.record(np.array(flags), 0.2, 0.6)
    assert len(shield.updates) == 4
    assert [u.thresholds.tolist() for u in shield.updates] == [
        u.thresholds.tolist() for u in reference.updates
    ]
    assert shield.thresholds == {"cross": float(reference.thresholds[0])}


def test_refuses_what_it_cannot_shield(spec):
    with pytest.raises(ValueError, match="flocking task"):
        ShieldedParallelEnv(raw_env(), ROOT / "specs" / "flocking" / "ds-maddpg.yaml")
    with pytest.raises(ValueError, match="dynamic shield"):
        ShieldedParallelEnv(raw_env(), ROOT / "specs" / "mpe-spread" / "maddpg.yaml")
    with pytest.raises(ValueError, match="agents"):
        ShieldedParallelEnv(simple_spread_v4.parallel_env(N=4, continuous_actions=True), spec)
    with pytest.raises(ValueError, match="mode"):
        ShieldedParallelEnv(raw_env(), spec, mode="none")
    with pytest.raises(ValueError, match="no category"):
        ShieldedParallelEnv(raw_env(), spec, thresholds={"col": 0.1})
    with pytest.raises(ValueError, match="no action for"):
        shield = ShieldedParallelEnv(raw_env(), spec)
        shield.reset(seed=0)
        shield.step({"agent_0": np.zeros(5, np.float32)})


@pytest.mark.slow  # a fresh interpreter imports numba and the shield
def test_importing_the_shield_needs_no_pettingzoo():
    code = "import sys, dsmarl.shield; assert 'pettingzoo' not in sys.modules, 'imported'"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT, timeout=120)
