"""Every bad input a new user tried: a clear one-line error naming what is wrong, the right exit
code, never a traceback, and no directory left behind. The cases run the command line in this
process (Typer's CliRunner); those that need a process of their own (Ray starts a cluster's
processes) run `python -m dsmarl`, and a few others run there too, for the real process's exit
code."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import traceback
from pathlib import Path

import pytest
import torch
from typer.testing import CliRunner

from dsmarl.cli import app

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "training" / "tiny-ds.yaml"
RECIPE = ROOT / "tests" / "experiments" / "tiny-recipe.yaml"
UNWRITABLE = "/proc/dsmarl-cannot-write-here"  # refused even to root

# Bad variants of the tiny spec: (name, YAML appended or replacing a line).
BAD_SPECS = {
    "hidden": ("  hidden_sizes: [16, 16]", "  hidden_sizes: [16, -1]"),
    "buffer": ("  buffer_size: 4000", "  buffer_size: 100"),
    "batch": ("  batch_size: 64", "  batch_size: true"),
    "initial": (
        "shield:\n  window: 10",
        "shield:\n  window: 10\n  categories:\n  - {name: col, metric: obstacle_clearance, threshold: {initial: 0.1, minimum: 0.2}}",
    ),
    "plugin": ("name: tiny-ds", "name: tiny-ds\nplugins: [replaces_builtin.py]"),
}
PLUGIN = """from dsmarl.spec import register_metric


@register_metric("obstacle_clearance")
def my_clearance(context, observations, actions):
    return observations[..., 0]
"""

# (id, arguments, exit code, what the message must name). {tiny}, {run}, ... are filled in below.
CASES = [
    ("seed -1", "train {tiny} --seed -1 --out {tmp}/a", 2, "--seed"),
    ("hidden size -1", "train {bad_hidden} --out {tmp}/a", 2, "hidden_sizes"),
    ("cuda without a GPU", "train {tiny} --device cuda --out {tmp}/a", 2, "--device cuda"),
    ("a device torch has not", "train {tiny} --device tpu --out {tmp}/a", 2, "--device 'tpu'"),
    (
        "episodes-scale inf",
        "train {tiny} --episodes-scale inf --out {tmp}/a",
        2,
        "--episodes-scale",
    ),
    (
        "episodes-scale nan",
        "train {tiny} --episodes-scale nan --out {tmp}/a",
        2,
        "--episodes-scale",
    ),
    (
        "episodes-scale too small",
        "train {tiny} --episodes-scale 1e-9 --out {tmp}/a",
        2,
        "--episodes-scale",
    ),
    ("threads -3", "train {tiny} --threads -3 --out {tmp}/a", 2, "--threads"),
    ("threads 0", "train {tiny} --threads 0 --out {tmp}/a", 2, "--threads"),
    ("out is a file", "train {tiny} --out {file}", 2, "is a file"),
    ("train: unwritable out", f"train {{tiny}} --out {UNWRITABLE}/run", 2, UNWRITABLE),
    ("plot: unwritable out", f"plot {{run}} --out {UNWRITABLE}", 2, UNWRITABLE),
    (
        "reproduce: unwritable out",
        f"reproduce {{recipe}} --budget test --out {UNWRITABLE}",
        2,
        UNWRITABLE,
    ),
    ("eval episodes -5", "eval {run} --episodes -5", 2, "--episodes"),
    ("eval episodes 0", "eval {run} --episodes 0", 2, "--episodes"),
    ("eval a half-made directory", "eval {half}", 2, "no trained policy"),
    (
        "ray without a cluster",
        "reproduce {recipe} --budget test --executor ray --address auto --out {tmp}/r",
        2,
        "Ray",
    ),
    (
        "unknown executor",
        "reproduce {recipe} --budget test --executor slurm --out {tmp}/r",
        2,
        "--executor",
    ),
    (
        "no readable checkpoint",
        "train {tiny} --out {corrupt} --resume --threads 1",
        1,
        "no checkpoint",
    ),
    ("buffer below warm-up", "train {bad_buffer} --out {tmp}/a", 2, "buffer_size"),
    ("batch_size true", "train {bad_batch} --out {tmp}/a", 2, "batch_size"),
    ("initial below minimum", "train {bad_initial} --out {tmp}/a", 2, "initial"),
    ("jobs 0", "reproduce {recipe} --budget test --jobs 0 --out {tmp}/r", 2, "--jobs"),
    ("seeds -1", "reproduce {recipe} --budget test --seeds -1 --out {tmp}/r", 2, "--seeds"),
    ("seeds 0", "reproduce {recipe} --budget test --seeds 0 --out {tmp}/r", 2, "--seeds"),
    ("unknown row", "reproduce {recipe} --budget test --rows Nope --out {tmp}/r", 2, "--rows"),
    ("thresholds col=-1", "eval {run} --thresholds col=-1,cross=0.2", 2, "col=-1"),
    ("thresholds nan", "eval {run} --thresholds col=0.1,cross=nan", 2, "finite"),
    ("no-shield with shield-from", "eval {run} --no-shield --shield-from {run}", 2, "--no-shield"),
    (
        "no-shield with thresholds",
        "eval {run} --no-shield --thresholds col=0.1,cross=0.2",
        2,
        "--no-shield",
    ),
    (
        "render a run with --policy",
        "render {run} --policy scripted --out {tmp}/x.gif",
        2,
        "--policy",
    ),
    (
        "address with the local executor",
        "reproduce {recipe} --budget test --address 10.0.0.1:6379 --out {tmp}/r",
        2,
        "--address",
    ),
    ("plugin replaces a built-in: validate", "spec validate {bad_plugin}", 2, "obstacle_clearance"),
    (
        "plugin replaces a built-in: train",
        "train {bad_plugin} --out {tmp}/a",
        2,
        "obstacle_clearance",
    ),
]


@pytest.fixture(scope="module")
def places(tmp_path_factory) -> dict[str, str]:
    from dsmarl.spec import load_spec
    from dsmarl.training import train

    root = tmp_path_factory.mktemp("cli")
    run = root / "run"
    train(load_spec(TINY), run, threads=1)
    half = root / "half"
    half.mkdir()
    shutil.copy(run / "spec.yaml", half / "spec.yaml")
    corrupt = root / "corrupt"
    shutil.copytree(run, corrupt)
    manifest = json.loads((corrupt / "manifest.json").read_text())
    (corrupt / "manifest.json").write_text(json.dumps({**manifest, "status": "running"}))
    for name in ("latest.pt", "previous.pt"):
        (corrupt / "checkpoints" / name).write_bytes(b"")
    file = root / "a-file"
    file.write_text("not a directory")
    (root / "replaces_builtin.py").write_text(PLUGIN)
    text = TINY.read_text()
    found = {"tiny": str(TINY), "run": str(run), "half": str(half), "corrupt": str(corrupt)}
    for name, (old, new) in BAD_SPECS.items():
        assert old in text, name
        path = root / f"bad-{name}.yaml"
        path.write_text(text.replace(old, new, 1))
        found[f"bad_{name}"] = str(path)
    return {**found, "file": str(file), "recipe": str(RECIPE), "tmp": str(root / "scratch")}


# Cases that need a process of their own, and cases also run as one (the exit code of the real
# entry point: a Typer usage error, a spec error, a run that failed).
OWN_PROCESS = {"ray without a cluster"}
ALSO_AS_A_PROCESS = {"seed -1", "hidden size -1", "no readable checkpoint"}


def _arguments(arguments: str, places: dict[str, str]) -> list[str]:
    return [part.format(**places) for part in arguments.split()]


def run_cli(arguments: str, places: dict[str, str]) -> tuple[int, str]:
    """`dsmarl ARGUMENTS` in a subprocess: its exit code and output."""
    result = subprocess.run(
        [sys.executable, "-m", "dsmarl", *_arguments(arguments, places)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    return result.returncode, result.stdout + result.stderr


def invoke_cli(arguments: str, places: dict[str, str]) -> tuple[int, str]:
    """`dsmarl ARGUMENTS` in this process: its exit code and output (a traceback if it raised)."""
    result = CliRunner().invoke(app, _arguments(arguments, places))
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        trace = "".join(traceback.format_exception(result.exception))
        return result.exit_code, result.output + "\n" + trace
    return result.exit_code, result.output


def _check(code: int, output: str, arguments: str, places: dict[str, str], expected: tuple):
    want_code, named = expected
    assert code == want_code, output
    assert "Traceback" not in output, output
    assert named in output, output
    if "{bad_" in arguments:  # spec errors name the file and the line
        assert "bad-" in output and "line" in output, output
    # A failed command leaves no directory behind where it was told to write.
    for made in re.findall(r"\{tmp\}/(\w+)", arguments):
        assert not Path(places["tmp"], made).exists(), f"{made} left behind"


def _skip_cuda_where_there_is_cuda(arguments: str) -> None:
    if "cuda" in arguments and torch.cuda.is_available():
        pytest.skip("this machine has CUDA")


@pytest.mark.parametrize(
    ("arguments", "code", "named"),
    [
        pytest.param(*c[1:], id=c[0], marks=pytest.mark.slow)
        if c[0] in OWN_PROCESS
        else pytest.param(*c[1:], id=c[0])
        for c in CASES
    ],
)
def test_bad_input_is_a_clear_error(request, places, arguments: str, code: int, named: str):
    _skip_cuda_where_there_is_cuda(arguments)
    case = request.node.callspec.id
    run = run_cli if case in OWN_PROCESS else invoke_cli
    _check(*run(arguments, places), arguments, places, (code, named))


@pytest.mark.slow  # a process each: the full suite runs them
@pytest.mark.parametrize(
    ("arguments", "code", "named"),
    [c[1:] for c in CASES if c[0] in ALSO_AS_A_PROCESS],
    ids=[c[0] for c in CASES if c[0] in ALSO_AS_A_PROCESS],
)
def test_the_real_entry_point_exits_with_the_same_code(
    places, arguments: str, code: int, named: str
):
    _skip_cuda_where_there_is_cuda(arguments)
    _check(*run_cli(arguments, places), arguments, places, (code, named))


@pytest.mark.slow
def test_threads_above_the_cores_warn_and_run(places, tmp_path: Path):
    # A process of its own: 64 threads set in this one would slow every test after it.
    code, output = run_cli(f"train {{tiny}} --threads 64 --quiet --out {tmp_path}/run", places)
    assert code == 0, output
    assert "warning: 64 threads on" in output
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    assert manifest["threads"]["torch"] == 64
    assert manifest["threads"]["numba"] <= 64  # what numba really runs, not what was asked
