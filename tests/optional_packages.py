"""Marks for tests that need a package some environments lack (imported by tests: tests/ is on
sys.path, as the directory of the root conftest.py)."""

from __future__ import annotations

import importlib.util

import pytest

# MPE's simple_spread needs mpe2, whose 1.2 release needs Python 3.11: without it, what uses the
# task skips.
needs_mpe2 = pytest.mark.skipif(
    importlib.util.find_spec("mpe2") is None, reason="MPE's simple_spread needs mpe2 (Python 3.11+)"
)


def mpe_marked(paths, ids=None):
    """pytest.params of `paths`, those under specs/mpe-spread or named mpe* marked needs_mpe2."""
    return [
        pytest.param(p, marks=needs_mpe2, id=None if ids is None else ids(p))
        if "mpe" in str(p)
        else pytest.param(p, id=None if ids is None else ids(p))
        for p in paths
    ]
