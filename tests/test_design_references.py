"""Every "design §N" reference in the repository resolves to a heading of docs/design.md."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = re.compile(r"design §(\d+)(?:-(\d+))?(?:, §(\d+))?", re.IGNORECASE)
SOURCES = (
    "dsmarl",
    "tests",
    "specs",
    "reproduce",
    "examples",
    "benchmarks",
    "README.md",
    "pyproject.toml",
)


def _headings() -> set[int]:
    text = (ROOT / "docs" / "design.md").read_text()
    return {int(n) for n in re.findall(r"^## (\d+)\. ", text, flags=re.MULTILINE)}


def _files():
    for name in SOURCES:
        path = ROOT / name
        yield from ([path] if path.is_file() else sorted(path.rglob("*")))


def test_every_design_reference_resolves():
    headings = _headings()
    assert headings, "docs/design.md has no numbered headings"
    unresolved, found = [], 0
    for path in _files():
        if path.suffix not in (".py", ".md", ".yaml", ".toml") or not path.is_file():
            continue
        text = path.read_text(errors="replace")
        old_style = "DESIGN" + " §"  # the first build's design file, which is not in the repo
        assert old_style not in text, f"{path}: an old-style reference to a file not in the repo"
        for match in REFERENCE.finditer(text):
            found += 1
            first, last, extra = match.groups()
            numbers = set(range(int(first), int(last or first) + 1)) | (
                {int(extra)} if extra else set()
            )
            if not numbers <= headings:
                unresolved.append(f"{path.relative_to(ROOT)}: {match.group(0)}")
    assert found > 10
    assert unresolved == []
