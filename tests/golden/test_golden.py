"""The golden runs reproduce bit for bit (golden.py says how to regenerate them).

Portable mode's numbers (expected/portable/) are checked on every CPU and never skip for the kind
of CPU; native mode's (expected/<cpu kind>/) where this kind of CPU has a set. Each mode trains in
a fresh process, since portable mode must be chosen before torch loads and pytest has loaded it.
A set made with other library versions skips, saying what differs; under CI=true it fails.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from golden import (
    EXPECTED_ROOT,
    PORTABLE_KIND,
    differences,
    golden_names,
    native_kind,
    version_mismatch,
)

GOLDEN = Path(__file__).resolve().with_name("golden.py")
pytestmark = pytest.mark.pinned
IN_CI = os.environ.get("CI", "").lower() == "true"


def _cannot_run(reason: str) -> None:
    if IN_CI:
        pytest.fail(f"golden numbers cannot be checked under CI: {reason}")
    pytest.skip(reason)


def _train_in_fresh_process(out: Path, portable: bool) -> Path:
    environ = {k: v for k, v in os.environ.items() if k != "DSMARL_PORTABLE"}
    command = [sys.executable, str(GOLDEN), "train", str(out)] + (
        ["--portable"] if portable else []
    )
    result = subprocess.run(command, env=environ, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def portable_runs(tmp_path_factory) -> Path:
    mismatch = version_mismatch(PORTABLE_KIND)
    if mismatch:
        _cannot_run(f"portable golden numbers were made with other library versions: {mismatch}")
    return _train_in_fresh_process(tmp_path_factory.mktemp("portable"), portable=True)


@pytest.fixture(scope="module")
def native_runs(tmp_path_factory) -> tuple[str, Path]:
    kind = native_kind()
    if not (EXPECTED_ROOT / kind).is_dir():
        # Not a failure, also under CI: native numbers belong to the CPU kinds that recorded
        # them, and expected/portable/ guards this one.
        pytest.skip(f"no native golden numbers for this kind of CPU ({kind})")
    mismatch = version_mismatch(kind)
    if mismatch:
        _cannot_run(f"native golden numbers were made with other library versions: {mismatch}")
    return kind, _train_in_fresh_process(tmp_path_factory.mktemp("native"), portable=False)


def test_every_golden_spec_has_portable_numbers_and_every_set_is_a_golden_run():
    # A native set holds the runs its CPU kind recorded: a run whose numbers changed on purpose
    # is recorded again on the kinds at hand, and its stale numbers leave the other kinds' sets.
    assert golden_names(), "no golden specs"
    sets = sorted(p for p in EXPECTED_ROOT.iterdir() if p.is_dir())
    assert EXPECTED_ROOT / PORTABLE_KIND in sets
    for name in golden_names():
        assert (EXPECTED_ROOT / PORTABLE_KIND / name / "eval.json").exists(), name
    for kind in sets:
        runs = {p.name for p in kind.iterdir() if p.is_dir()}
        assert runs <= set(golden_names()), f"{kind.name}: {sorted(runs - set(golden_names()))}"
        assert runs, f"{kind.name} holds no golden run"


@pytest.mark.parametrize("name", golden_names())
def test_portable_golden_run_reproduces_bit_for_bit(name: str, portable_runs: Path):
    assert differences(portable_runs / name, EXPECTED_ROOT / PORTABLE_KIND / name) == []


# Native sets guard the native mode of the committed runs on their CPU kinds; the portable
# set guards every refactoring in the fast loop, the native ones run in the whole suite.
@pytest.mark.slow
@pytest.mark.parametrize("name", golden_names())
def test_native_golden_run_reproduces_bit_for_bit(name: str, native_runs: tuple[str, Path]):
    kind, runs = native_runs
    if not (EXPECTED_ROOT / kind / name).is_dir():
        pytest.skip(f"expected/{kind}/ has no numbers of {name}: record them on this kind of CPU")
    assert differences(runs / name, EXPECTED_ROOT / kind / name) == []


def test_manifests_say_which_mode_ran(portable_runs: Path):
    from dsmarl.common.portable import SETTINGS

    machine = json.loads((portable_runs / golden_names()[0] / "manifest.json").read_text())[
        "machine"
    ]
    assert machine["portable"] is True
    assert machine["settings"] == SETTINGS
    assert machine["torch_cpu_capability"] == "DEFAULT"


@pytest.mark.slow
def test_native_manifest_says_native(native_runs: tuple[str, Path]):
    _, runs = native_runs
    machine = json.loads((runs / golden_names()[0] / "manifest.json").read_text())["machine"]
    assert machine["portable"] is False
    assert machine["torch_cpu_capability"] == native_runs[0].rsplit("-", 1)[1]
