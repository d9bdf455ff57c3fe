"""What a shield's plugins must return, checked where a mistake would otherwise pass silently:

    metric  (observations (B, n, D), actions (B, n, A), context) -> (B, n) finite numbers
    backup  (observations (B, n, D), context, settings)          -> (B, n, A) finite numbers

A NaN metric never satisfies `I_m <= th_m`, so its category would judge nothing unsafe and its
threshold drift; a (B, n, 1) metric would fail later in numpy, naming nothing of the user's.
`probe_shield` calls every metric and the backup once on a small batch before anything runs
(`dsmarl spec validate`, `dsmarl train`); `checked_metric` and `checked_backup` are the one
`isfinite` per call that the shield's general path (user code) pays at every step.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class ShieldContractError(ValueError):
    """A plugin returned what its contract rules out; `field` is its spec field's path."""

    def __init__(self, field: tuple, message: str) -> None:
        super().__init__(message)
        self.field = field
        self.message = message


def _first_bad(values: np.ndarray) -> str:
    """Where the first non-finite entry lies, as environment and agent."""
    first = tuple(np.argwhere(~np.isfinite(values))[0])
    return f"{values[first]} at environment {first[0]}, agent {first[1]}"


def checked_metric(values, category: str, metric: str, index: int, expected: tuple) -> np.ndarray:
    """The metric's values, if they are (B, n) finite numbers; else ShieldContractError."""
    values = np.asarray(values)
    field = ("shield", "categories", index, "metric")
    if values.shape != expected:
        raise ShieldContractError(
            field,
            f"metric {metric!r} of category {category!r} returned shape {values.shape}; "
            f"(B, n) = {expected} expected, one value per environment and agent",
        )
    if not np.issubdtype(values.dtype, np.number) or not np.isfinite(values).all():
        where = _first_bad(values) if np.issubdtype(values.dtype, np.number) else values.dtype
        raise ShieldContractError(
            field,
            f"metric {metric!r} of category {category!r} returned a non-finite value ({where}); "
            "a NaN is never <= a threshold, so the category would judge nothing unsafe",
        )
    return values


def checked_backup(actions, policy: str, expected: tuple) -> np.ndarray:
    """The backup's actions, if they are (B, n, A) finite numbers; else ShieldContractError."""
    actions = np.asarray(actions)
    field = ("shield", "backup", "policy")
    if actions.shape != expected:
        raise ShieldContractError(
            field,
            f"backup policy {policy!r} returned actions of shape {actions.shape}; (B, n, A) = "
            f"{expected} expected",
        )
    if not np.isfinite(actions).all():
        raise ShieldContractError(
            field, f"backup policy {policy!r} returned a non-finite action ({_first_bad(actions)})"
        )
    return actions


def probe_shield(
    shield, observations: np.ndarray, metric_names: Sequence[str], backup_name: str
) -> None:
    """Call every metric (on actions drawn in the bounds) and the backup once on `observations`
    (B, n, D), checking each against its contract. Draws from a generator of its own: no stream
    of a run moves."""
    obs = np.ascontiguousarray(observations, dtype=np.float64)
    context = shield.context
    rng = np.random.default_rng(0)
    actions = rng.uniform(
        context.action_low, context.action_high, (*obs.shape[:2], context.action_dim)
    )
    for index, (category, function) in enumerate(
        zip(shield.names, shield.metric_functions, strict=True)
    ):
        checked_metric(
            function(obs, actions, context), category, metric_names[index], index, obs.shape[:2]
        )
    expected = (*obs.shape[:2], context.action_dim)
    checked_backup(shield.backup_function(obs, context, shield.backup_spec), backup_name, expected)
