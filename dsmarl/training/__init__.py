"""The training loop, run directories, checkpoints and evaluation.

spec = prepare_spec("specs/flocking/ds-maddpg.yaml", seed=1, episodes_scale=0.01)
result = train(spec, "runs/ds-maddpg-s1")          # eval.json's content
evaluate_run("runs/maddpg-s1", shield_from="runs/ds-maddpg-s1")
"""

from dsmarl.training.progress import LogReporter, Reporter, RichReporter
from dsmarl.training.run import (
    RunFailed,
    RunInputError,
    check_spec,
    prepare_spec,
    read_run_spec,
    run_status,
    train,
)
from dsmarl.training.trained_policy import evaluate_run, load_policy, parse_thresholds
from dsmarl.training.trainer import Trainer

__all__ = [
    "LogReporter",
    "Reporter",
    "RichReporter",
    "RunFailed",
    "RunInputError",
    "Trainer",
    "check_spec",
    "evaluate_run",
    "load_policy",
    "parse_thresholds",
    "prepare_spec",
    "read_run_spec",
    "run_status",
    "train",
]
