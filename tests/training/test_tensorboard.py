"""logging.tensorboard: the run also writes TensorBoard event files (when tensorboard is there)."""

from pathlib import Path

import pytest

from dsmarl.spec import ExperimentSpec, load_spec
from dsmarl.training import train

HERE = Path(__file__).resolve().parent


def test_tensorboard_event_files_are_written(tmp_path: Path):
    pytest.importorskip("tensorboard")
    data = load_spec(HERE / "tiny-ds.yaml").model_dump()
    data["logging"]["tensorboard"] = True
    data["schedule"] = data["schedule"][:1]
    run = tmp_path / "run"
    train(ExperimentSpec.model_validate(data), run, threads=1)
    events = list((run / "tensorboard").glob("events.out.tfevents.*"))
    assert events and events[0].stat().st_size > 0
