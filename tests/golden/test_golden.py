"""The golden runs reproduce bit for bit (tests/golden/golden.py says how to regenerate them)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from golden import (
    WALL_TIME,
    current_versions,
    expected_dir,
    golden_names,
    machine_kind,
    read_metrics,
    train_golden,
)

EXPECTED = expected_dir()


def _version_mismatch() -> str | None:
    if not (EXPECTED / "versions.json").exists():
        return f"none recorded for this kind of CPU ({machine_kind()}); python tests/golden/golden.py records them"
    recorded = json.loads((EXPECTED / "versions.json").read_text())
    current = current_versions()
    different = [
        f"{k} {recorded[k]} recorded, {current.get(k)} here"
        for k in recorded
        if recorded[k] != current.get(k)
    ]
    return "; ".join(different) or None


def test_every_golden_spec_has_recorded_numbers():
    assert golden_names(), "no golden specs"
    recorded = sorted(p for p in EXPECTED.parent.iterdir() if p.is_dir())
    assert recorded, "no golden numbers recorded for any kind of CPU"
    for name in golden_names():
        assert all((kind / name / "eval.json").exists() for kind in recorded), name


@pytest.mark.parametrize("name", golden_names())
def test_golden_run_reproduces_bit_for_bit(name: str, tmp_path: Path):
    mismatch = _version_mismatch()
    if mismatch:
        pytest.skip(f"golden numbers were made with other library versions: {mismatch}")
    run = train_golden(name, tmp_path / name)
    expected = read_metrics(EXPECTED / name / "metrics.csv")
    actual = read_metrics(run / "metrics.csv")
    assert len(actual) == len(expected)
    for window, (want, got) in enumerate(zip(expected, actual, strict=True), start=1):
        differing = {
            k: (v, got.get(k)) for k, v in want.items() if k != WALL_TIME and got.get(k) != v
        }
        assert not differing, f"window {window}: {differing}"
    assert json.loads((run / "eval.json").read_text()) == json.loads(
        (EXPECTED / name / "eval.json").read_text()
    )
