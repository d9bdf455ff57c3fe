"""The shielded environment through a MARL library's PettingZoo-facing wrapper: TorchRL's
PettingZooWrapper over a ShieldedParallelEnv passes TorchRL's own check_env_specs and rolls out
with the shield acting (the keep-out task of examples/keepout, 4 agents, 3-D forces), on a task
whose reset returns infos of its own: TorchRL builds its info spec from them, so the shield's
report must be flat, typed and there from reset on; it reaches the TensorDict, its overrides
equal to the wrapper's own count, the task's own info beside it."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("torchrl")
pytest.importorskip("pettingzoo")

from dsmarl.shield import Category, ShieldedParallelEnv
from dsmarl.spec.plugins import import_file

keepout = import_file(Path(__file__).resolve().parents[2] / "examples" / "keepout" / "keepout.py")


class KeepOutWithInfos(keepout.KeepOutEnv):
    """The keep-out task whose reset, too, reports each agent's `in_zone`."""

    def reset(self, seed=None, options=None):
        observations, _ = super().reset(seed=seed, options=options)
        return observations, {a: {"in_zone": False} for a in self.agents}


def shielded() -> ShieldedParallelEnv:
    return ShieldedParallelEnv(
        KeepOutWithInfos(n_agents=4, dims=3, max_steps=60, zone_radius=1.3),
        categories=[Category("zone", keepout.zone_clearance, threshold=0.3)],
        backup=keepout.zone_escape,
        observation={"velocity": (0, 3), "position": (3, 6), "zone": (6, 9), "target": (9, 12)},
        constants={"zone_radius": 1.3, "target_radius": 0.4},
        motion={"dt": 0.1, "damping": 0.25, "sensitivity": 3.0, "mass": 1.0, "max_speed": 1.0},
    )


def test_torchrls_pettingzoo_wrapper_checks_and_rolls_out_the_shielded_env():
    env = shielded()
    # --8<-- [start:torchrl]
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    wrapped = PettingZooWrapper(env, categorical_actions=False, use_mask=False, seed=0)
    check_env_specs(wrapped)  # TorchRL's own check of specs against a rollout
    rollout = wrapped.rollout(60)  # a TensorDict: rollout["agent", "action"] is (60, 4, 3)
    overrides = rollout["next", "agent", "info", "shield_overridden"]  # (60, 4): 1.0 if overridden
    # --8<-- [end:torchrl]
    group = next(iter(wrapped.group_map))  # TorchRL groups agents by name: one group here
    assert group == "agent"
    assert rollout[group, "action"].shape == (60, 4, 3)
    assert rollout["next", group, "observation"].shape == (60, 4, 12)
    assert env.overridden_actions > 0  # random actions near the zone: the backup stepped in
    assert int(overrides.sum()) > 0  # TorchRL stores the bools as 0.0 and 1.0
    before = env.overridden_actions  # check_env_specs stepped it too: count one rollout alone
    again = wrapped.rollout(60)
    counted = int(again["next", group, "info", "shield_overridden"].sum())
    assert counted == env.overridden_actions - before > 0
    info = rollout["next", group, "info"]
    assert {"in_zone", "shield_terminated", "shield_unsafe_zone"} <= set(info.keys())
