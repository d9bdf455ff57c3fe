from pathlib import Path

import pytest

from dsmarl.spec import ExperimentSpec, load_spec

HERE = Path(__file__).resolve().parent


@pytest.fixture
def tiny_spec() -> ExperimentSpec:
    return load_spec(HERE / "tiny-ds.yaml")


@pytest.fixture
def change():
    return with_changes


def with_changes(spec: ExperimentSpec, **sections) -> ExperimentSpec:
    """A copy of `spec` with some sections' fields replaced, revalidated."""
    data = spec.model_dump()
    for section, changes in sections.items():
        if isinstance(changes, dict) and isinstance(data.get(section), dict):
            data[section].update(changes)
        else:
            data[section] = changes
    return ExperimentSpec.model_validate(data)


def run_numbers(run: Path) -> tuple[list[dict], dict]:
    """What a run computed: metrics.csv less its wall-time column, and eval.json."""
    from dsmarl.training.metrics_log import WALL_TIME
    from dsmarl.training.run_dir import RunDir

    rows = RunDir(run).metric_rows()
    for row in rows:
        row.pop(WALL_TIME)
    return rows, RunDir(run).evaluation()


@pytest.fixture
def numbers():
    """`numbers(run)`: metrics.csv (wall time aside) and eval.json, to compare two runs."""
    return run_numbers


@pytest.fixture(scope="session")
def tiny_reference(tmp_path_factory) -> Path:
    """tiny-ds.yaml trained once, uninterrupted, on one thread: what every resume must give."""
    from dsmarl.training import train

    run = tmp_path_factory.mktemp("tiny-reference") / "run"
    train(load_spec(HERE / "tiny-ds.yaml"), run, threads=1)
    return run


@pytest.fixture
def killed_mid_episode(monkeypatch, numbers):
    """`killed_mid_episode(spec_path, run, reference)`: train into `run` until SIGTERM lands once
    5 windows have closed, inside an open window, with every copy of a PettingZoo task
    mid-episode; check the checkpoint is there; resume; the numbers must be the reference's."""
    import os
    import signal

    from dsmarl.training import train
    from dsmarl.training.run_dir import RunDir
    from dsmarl.training.stop_signals import RunInterrupted
    from dsmarl.training.trainer import Trainer

    def check(spec_path: Path, run: Path, reference: Path) -> None:
        step = Trainer.step

        def step_then_signal(self: Trainer):
            rows = step(self)
            if self.counters.windows == 5 and self.clock.filled > 0 and self.env._steps.min() > 0:
                os.kill(os.getpid(), signal.SIGTERM)
            return rows

        monkeypatch.setattr(Trainer, "step", step_then_signal)
        with pytest.raises(RunInterrupted):
            train(load_spec(spec_path), run, threads=1)
        assert RunDir(run).checkpoints.load_latest()["env"]["steps"].min() > 0  # mid-episode
        monkeypatch.undo()
        train(load_spec(spec_path), run, resume=True, threads=1)
        assert numbers(run) == numbers(reference)

    return check
