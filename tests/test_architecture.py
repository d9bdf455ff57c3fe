"""The layering of design §1, enforced: import-linter's contracts in
pyproject.toml, and no import cycle anywhere in dsmarl."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_are_kept():
    lint = shutil.which("lint-imports")
    if lint is None:
        pytest.skip("import-linter is not installed (pip install -e '.[dev]')")
    result = subprocess.run([lint], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout


def _cycles(graph, modules: set[str]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    for root in sorted(modules):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.find_modules_directly_imported_by(root) & modules)))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        found.append(sorted(component))
            elif child not in index:
                index[child] = low[child] = counter
                counter += 1
                stack.append(child)
                on_stack.add(child)
                work.append(
                    (child, iter(sorted(graph.find_modules_directly_imported_by(child) & modules)))
                )
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    return found


def test_no_import_cycle_in_dsmarl():
    grimp = pytest.importorskip("grimp")
    graph = grimp.build_graph("dsmarl", exclude_type_checking_imports=True)
    # Package __init__ files re-export their modules; a module importing its own package's
    # __init__ is not a cycle of meaning, so packages are left out of the graph searched.
    modules = {m for m in graph.modules if not (ROOT / Path(*m.split("."))).is_dir()}
    assert _cycles(graph, modules) == []


def test_spec_validate_imports_no_torch():
    """Checking a spec builds its shield, not a learner: torch (about 3 s to import) stays out."""
    script = (
        "import sys\n"
        "from typer.testing import CliRunner\n"
        "from dsmarl.cli import app\n"
        "specs = ['specs/flocking/ds-maddpg.yaml', 'specs/flocking/sailr-matd3.yaml']\n"
        "result = CliRunner().invoke(app, ['spec', 'validate', *specs])\n"
        "assert result.exit_code == 0, result.output\n"
        "print(sorted(m for m in sys.modules if m == 'torch' or m.startswith('torch.')))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]", result.stdout


def test_the_flocking_task_trains_without_the_optional_packages(tmp_path):
    """pettingzoo, gymnasium, mpe2 and torchrl are no dependencies of dsmarl's own: with none of
    them importable, the CLI trains the flocking task (a few windows of the tiny spec)."""
    script = (
        "import sys\n"
        "for name in ('pettingzoo', 'gymnasium', 'mpe2', 'torchrl', 'ray'):\n"
        "    sys.modules[name] = None  # an import of it raises ImportError\n"
        "from typer.testing import CliRunner\n"
        "from dsmarl.cli import app\n"
        f"arguments = ['train', 'tests/training/tiny-ds.yaml', '--out', r'{tmp_path / 'run'}',\n"
        "             '--episodes-scale', '0.25', '--threads', '1', '--quiet']\n"
        "result = CliRunner().invoke(app, arguments)\n"
        "assert result.exit_code == 0, (result.output, result.exception)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "run" / "eval.json").is_file()
