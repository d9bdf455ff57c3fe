"""`dsmarl eval`: any trained policy under any execution-time shield.

A plain policy under DS-MADDPG's final shield is the comparison that tells what training with
the shield bought, beyond what the same shield gives at execution time (the methods, design §5).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from dsmarl.envs import make_vec_env
from dsmarl.shield import DynamicShield, conservative_thresholds
from dsmarl.spec import EnvSpec, ExperimentSpec, ShieldSpec
from dsmarl.spec.shield import contact_floor
from dsmarl.training.checkpoints import read_tensor_file
from dsmarl.training.greedy_evaluation import evaluate, evaluation_seed
from dsmarl.training.methods import DynamicShieldMethod, PlainMethod, build_learner, build_method
from dsmarl.training.run import RunInputError, check_device, read_run_spec
from dsmarl.training.run_dir import RunDir


def load_policy(run_dir: str | Path, device: str = "cpu"):
    """The run's spec, its trained learner (on `device`) and its final thresholds {category:
    value}."""
    spec, learner, _, thresholds = _load(run_dir, device)
    return spec, learner, thresholds


def _load(run_dir: str | Path, device: str = "cpu"):
    """(spec, learner on `device`, its method bound to it, final thresholds) of a finished run,
    whichever device trained it."""
    check_device(device)
    run = RunDir(run_dir)
    spec = read_run_spec(run_dir)
    path = run.policy_file
    if not path.exists():
        raise RunInputError(
            f"{run_dir} has no trained policy yet ({path} is missing); finish or resume the run first"
        )
    saved = read_tensor_file(path, "trained policy")
    env = make_vec_env(spec.env, seed=0, num_envs=1)
    method = build_method(spec)
    learner = build_learner(spec, env, method, device)
    learner.load_state_dict(saved["learner"])
    method.bind(learner)
    method.load_policy_state(_method_state(saved))
    return spec, learner, method, dict(saved["thresholds"])


def _method_state(saved: dict) -> dict | None:
    """The method's part of a policy file; a SAILR policy written before the cost critic moved
    to its method kept it among the learner's networks."""
    if "method" in saved:
        return saved["method"]
    if "cost_critic" in saved["learner"]:
        return {"cost_critic": saved["learner"]["cost_critic"]}
    return None


def _own_thresholds(spec: ExperimentSpec, method: PlainMethod, thresholds: dict) -> np.ndarray:
    names = [c.name for c in spec.shield.categories]
    if not method.dynamic:
        return np.zeros(len(names))  # no dynamic shield: the thresholds are never read
    missing = [n for n in names if n not in thresholds]
    if missing:
        raise RunInputError(f"the run's policy.pt has no final threshold for {', '.join(missing)}")
    return np.array([thresholds[n] for n in names])


def parse_thresholds(text: str) -> dict[str, float]:
    """'col=0.15,cross=0.25' -> {'col': 0.15, 'cross': 0.25}."""
    result = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, sep, value = part.partition("=")
        try:
            if not sep:
                raise ValueError
            number = float(value)
        except ValueError:
            raise RunInputError(
                f"--thresholds: expected name=value pairs like col=0.15,cross=0.25, got {part!r}"
            ) from None
        if not math.isfinite(number):
            raise RunInputError(
                f"--thresholds: {name.strip()} must be a finite number, got {value}"
            )
        result[name.strip()] = number
    if not result:
        raise RunInputError("--thresholds: expected name=value pairs like col=0.15,cross=0.25")
    return result


def _dynamic_filter(shield_spec: ShieldSpec, spec: ExperimentSpec, thresholds: dict[str, float]):
    names = [c.name for c in shield_spec.categories]
    unknown = sorted(set(thresholds) - set(names))
    missing = [n for n in names if n not in thresholds]
    if unknown or missing:
        raise RunInputError(
            f"thresholds must name exactly the categories {', '.join(names)}; unknown {unknown}, missing {missing}"
        )
    for category in shield_spec.categories:
        floor, ceiling = category.threshold.minimum, category.threshold.maximum
        if floor == "contact":  # the metric's contact value on this (the policy's) task
            floor = contact_floor(category.metric, spec.env)
        value = thresholds[category.name]
        if (floor is not None and value < floor) or (ceiling is not None and value > ceiling):
            raise RunInputError(
                f"--thresholds: {category.name}={value} is outside the category's range "
                f"[{floor}, {ceiling}]"
            )
    dynamic = spec.model_copy(update={"shield": shield_spec.model_copy(update={"kind": "dynamic"})})
    return DynamicShieldMethod(dynamic), np.array([thresholds[n] for n in names]), thresholds


def evaluate_run(
    run_dir: str | Path,
    *,
    episodes: int | None = None,
    no_shield: bool = False,
    shield_from: str | Path | None = None,
    thresholds: dict[str, float] | None = None,
    final_thresholds: str | None = None,
    conservative_windows: int | None = None,
    precision_steps: int = 0,
    device: str = "cpu",
) -> dict[str, Any]:
    """Evaluate a run's policy (on the torch `device`): its own shield (default), none, another
    run's, or at thresholds.

    final_thresholds 'last' or 'conservative' (design §12) re-chooses the thresholds of the own
    or --shield-from shield from that run's threshold history, without training again;
    precision_steps k > 0 adds the dynamic shield's precision per category (greedy_evaluation).
    """
    _check_options(episodes, no_shield, shield_from, thresholds, final_thresholds)
    spec, learner, method, own_thresholds = _load(run_dir, device)
    episodes = episodes or spec.evaluation.episodes
    if no_shield:
        action_filter, th, shield = method.without_shield(), np.zeros(0), "none"
    elif shield_from is not None:
        other_spec, _, other_method, other_thresholds = _load(shield_from, device)
        if not other_method.dynamic:
            raise RunInputError(
                f"--shield-from {shield_from}: that run has no dynamic shield (kind {other_method.kind})"
            )
        other_thresholds = _rechosen(
            shield_from, other_spec, other_thresholds, final_thresholds, conservative_windows
        )
        action_filter, th, used = _dynamic_filter(other_spec.shield, spec, other_thresholds)
        shield = {"from": str(shield_from), "thresholds": used}
    elif thresholds is not None:
        base = spec.shield if method.dynamic else ShieldSpec()
        action_filter, th, used = _dynamic_filter(base, spec, thresholds)
        shield = {"thresholds": used}
    else:
        if method.dynamic:
            own_thresholds = _rechosen(
                run_dir, spec, own_thresholds, final_thresholds, conservative_windows
            )
        action_filter, th = method, _own_thresholds(spec, method, own_thresholds)
        shield = {"own": method.kind, "thresholds": own_thresholds}
    if final_thresholds is not None and isinstance(shield, dict) and "thresholds" in shield:
        shield["final_thresholds"] = final_thresholds
    categories = action_filter.spec.shield.categories if action_filter.dynamic else ()
    rates = evaluate(
        learner, spec.env, action_filter, th, episodes, evaluation_seed(spec.seed, 0),
        precision_steps=precision_steps, categories=categories,
    )  # fmt: skip
    return {"run": str(run_dir), "shield": shield, **rates}


def _check_options(episodes, no_shield, shield_from, thresholds, final_thresholds) -> None:
    if shield_from is not None and thresholds is not None:
        raise RunInputError("give --shield-from or --thresholds, not both")
    if no_shield and (shield_from is not None or thresholds is not None):
        raise RunInputError(
            "--no-shield evaluates without a shield; it cannot go with --shield-from or --thresholds"
        )
    if final_thresholds is not None and (no_shield or thresholds is not None):
        raise RunInputError(
            "--final-thresholds re-chooses a run's own (or --shield-from) thresholds; it cannot go with --no-shield or --thresholds"
        )
    if final_thresholds not in (None, "last", "conservative"):
        raise RunInputError(
            f"--final-thresholds must be last or conservative, got {final_thresholds!r}"
        )
    if episodes is not None and episodes < 1:
        raise RunInputError(f"--episodes must be >= 1, got {episodes}")


def _rechosen(
    run_dir, spec: ExperimentSpec, thresholds: dict, rule: str | None, windows: int | None
) -> dict:
    """A finished DS run's final thresholds by `rule`, from the history in its eval.json."""
    if rule is None:
        return thresholds
    history = RunDir(run_dir).evaluation().get("threshold_history", [])
    names = [c.name for c in spec.shield.categories]
    after_each_window = [np.array([entry[n] for n in names]) for entry in history[1:]]
    if rule == "last" or not after_each_window:
        chosen = (
            after_each_window[-1] if after_each_window else np.array([thresholds[n] for n in names])
        )
    else:
        chosen = conservative_thresholds(
            after_each_window, windows or spec.evaluation.conservative_windows
        )
    return {n: float(v) for n, v in zip(names, chosen, strict=True)}


class ShieldedPolicy:
    """A run's greedy policy under a shield: `policy(observations) -> actions`, and
    `policy.overridden()`, the agents whose action the shield replaced in the last call."""

    def __init__(self, learner: Any, action_filter: Any, thresholds: np.ndarray) -> None:
        self.learner, self.action_filter, self.thresholds = learner, action_filter, thresholds
        self._overridden = np.zeros((0, 0), dtype=bool)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        proposed = self.learner.act(observations, 0.0)
        filtered = self.action_filter(observations, proposed, "intervene", self.thresholds)
        self._overridden = np.asarray(filtered.overridden, dtype=bool)
        return filtered.applied

    def overridden(self) -> np.ndarray:
        return self._overridden


def shielded_policy(
    run_dir: str | Path, shield: bool = True, device: str = "cpu"
) -> tuple[Any, ShieldedPolicy]:
    """(spec, policy): a run's greedy policy under its own final shield (or none)."""
    spec, learner, method, thresholds = _load(run_dir, device)
    action_filter = method if shield else method.without_shield()
    return spec, ShieldedPolicy(learner, action_filter, _own_thresholds(spec, method, thresholds))


def render_run(
    out: str | Path,
    run_dir: str | Path | None = None,
    *,
    policy: str | None = None,
    episodes: int = 1,
    seed: int = 0,
    shield: bool = True,
    device: str = "cpu",
) -> Path:
    """`dsmarl render`: a GIF of a run's trained policy, or of a built-in policy (no run)."""
    from dsmarl.envs.flocking import render_gif

    if run_dir is not None:
        if policy is not None:
            raise RunInputError("--policy picks a built-in policy; a run directory brings its own")
        spec, act = shielded_policy(run_dir, shield=shield, device=device)
        if spec.env.kind != "flocking":
            from dsmarl.envs.pettingzoo_render import render_pettingzoo_gif

            return render_pettingzoo_gif(out, spec.env, act, episodes, seed)
        return render_gif(
            out, act, episodes, seed, spec.env.task_options(), overridden=act.overridden
        )
    policy = policy or "scripted"
    if policy not in ("random", "backup", "scripted"):
        raise RunInputError(f"--policy must be random, backup or scripted, got {policy!r}")
    if not shield:
        raise RunInputError("--no-shield applies to a run directory's policy")
    backup = None
    if policy == "backup":
        backup = DynamicShield.from_spec(ShieldSpec(), EnvSpec()).backup
    return render_gif(out, policy, episodes, seed, backup_policy=backup)
