"""The dynamic shield of DS-MARL: the threshold rule (Eq. (1)) and its controller, the safety
metrics, the backup policy, the terminate / intervene shield and SAILR's intervention rule.

Importing this package registers the built-in metrics `obstacle_clearance` (I_col) and
`agent_clearance` (I_cross) and the backup policy `repulsive_field` in `dsmarl.core.registry`.
Pure numpy and numba; no torch, and nothing of `dsmarl.envs` (observations are read through
the layouts of `dsmarl.core.layout` only).  `ShieldedParallelEnv`, the shield around any
PettingZoo task (design §15), is imported on first use, since it needs pettingzoo.
"""

from __future__ import annotations

from dsmarl.shield import backup, metrics
from dsmarl.shield.backup import repulsive_action, repulsive_field
from dsmarl.shield.category import Category
from dsmarl.shield.dynamic import MODES, DynamicShield, ShieldDecision
from dsmarl.shield.metrics import (
    agent_clearance,
    agent_clearance_metric,
    displacement,
    obstacle_clearance,
    obstacle_clearance_metric,
)
from dsmarl.shield.prior_knowledge import ShieldContext
from dsmarl.shield.sailr import sailr_actions, sailr_intervene
from dsmarl.shield.thresholds import (
    ThresholdController,
    WindowUpdate,
    conservative_thresholds,
    update_threshold,
)

__all__ = [
    "MODES",
    "Category",
    "DynamicShield",
    "ShieldContext",
    "ShieldDecision",
    "ShieldedParallelEnv",
    "ThresholdController",
    "WindowUpdate",
    "agent_clearance",
    "agent_clearance_metric",
    "backup",
    "conservative_thresholds",
    "displacement",
    "metrics",
    "obstacle_clearance",
    "obstacle_clearance_metric",
    "repulsive_action",
    "repulsive_field",
    "sailr_actions",
    "sailr_intervene",
    "update_threshold",
]


def __getattr__(name: str):
    if name == "ShieldedParallelEnv":
        from dsmarl.shield.parallel_env import ShieldedParallelEnv

        return ShieldedParallelEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
