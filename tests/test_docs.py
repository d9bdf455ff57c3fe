"""The README and the docs site say what the code is: generated pages current, the site builds
with --strict, every relative link resolves, every command and spec field is documented, the
README's Table I is the committed report's, and no sentence tells the project's history."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
import typer

from dsmarl.cli import app
from dsmarl.spec import spec_schema

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = ROOT / "README.md"
GENERATED = (DOCS / "cli.md", DOCS / "spec-reference.md")
REGENERATE = "python scripts/generate_docs.py"
TABLE1_REPORT = DOCS / "results" / "paper" / "table1" / "report.md"
MPE_REPORT = DOCS / "results" / "published" / "mpe-spread" / "report.md"


def _pages() -> list[Path]:
    """The site's own pages (docs/results holds the reports, which the tool writes)."""
    return sorted(DOCS.glob("*.md"))


def _generator():
    spec = importlib.util.spec_from_file_location(
        "generate_docs", ROOT / "scripts" / "generate_docs.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# --- generated pages -------------------------------------------------------------------------


@pytest.mark.pinned  # the CLI page is typer's rendering, which changes between releases
def test_generated_pages_match_the_code():
    for path, text in _generator().pages().items():
        committed = path.read_text(encoding="utf-8") if path.exists() else ""
        assert committed == text, (
            f"{path.relative_to(ROOT)} differs from what the code generates; run {REGENERATE}"
        )


def test_every_included_file_reads_as_its_file_on_every_page():
    """Examples and reports copied into pages (README, docs/) are their files' current text,
    and no page leaves the copying to a site-only extension."""
    generator = _generator()
    included = generator.included_pages()
    assert ROOT / "docs" / "pettingzoo.md" in included and ROOT / "docs" / "plugins.md" in included
    for path, text in included.items():
        assert path.read_text(encoding="utf-8") == text, (
            f"{path.relative_to(ROOT)} includes a file that has changed; run {REGENERATE}"
        )
    for page in [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]:
        assert "--8<--" not in page.read_text(encoding="utf-8"), page


def test_the_spec_reference_has_every_field_of_the_schema():
    documented = _reference_fields((DOCS / "spec-reference.md").read_text(encoding="utf-8"))
    schema = json.loads(spec_schema())
    missing = sorted(_schema_fields(schema, schema) - documented)
    assert not missing, f"fields missing from docs/spec-reference.md: {missing}; run {REGENERATE}"
    assert len(documented) > 80  # every section was parsed, not just the first


def _schema_fields(node: dict, schema: dict, path: str = "") -> set[tuple[str, str]]:
    """(section path, field) for every property of the JSON Schema, nested models included."""
    fields = set()
    for name, prop in node.get("properties", {}).items():
        fields.add((path, name))
        child = f"{path}.{name}" if path else name
        for model, suffix in _refs(prop):
            fields |= _schema_fields(schema["$defs"][model], schema, child + suffix)
    return fields


def _refs(prop: dict, suffix: str = "") -> list[tuple[str, str]]:
    """The $defs a property refers to, with "[]" per level of list or map."""
    if "$ref" in prop:
        return [(prop["$ref"].rsplit("/", 1)[-1], suffix)]
    found = []
    for key in ("anyOf", "oneOf", "allOf"):
        for option in prop.get(key, []):
            found += _refs(option, suffix)
    for key in ("items", "additionalProperties"):
        if isinstance(prop.get(key), dict):
            found += _refs(prop[key], suffix + "[]")
    for option in prop.get("prefixItems", []):
        found += _refs(option, suffix + "[]")
    return found


def _reference_fields(text: str) -> set[tuple[str, str]]:
    fields, section = set(), None
    for line in text.splitlines():
        heading = re.match(r"## (?:`([^`]+)`|Top level) \(\w+\)$", line)
        if heading:
            section = heading.group(1) or ""
        row = re.match(r"\| `(\w+)` \|", line)
        if row and section is not None:
            fields.add((section, row.group(1)))
    return fields


# --- the site --------------------------------------------------------------------------------


@pytest.mark.slow
def test_the_site_builds_with_strict(tmp_path):
    pytest.importorskip("material", reason="mkdocs-material is in the dev extra")
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert result.returncode == 0, result.stdout + result.stderr
    # The included report and example really were included, not left as snippet markers.
    results_page = (tmp_path / "results" / "index.html").read_text(encoding="utf-8")
    assert "Claims of the paper" in results_page and "--8&lt;--" not in results_page
    assert "obstacle_lookahead" in (tmp_path / "plugins" / "index.html").read_text()


# --- links -----------------------------------------------------------------------------------

LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^(```|~~~).*?^\1", re.MULTILINE | re.DOTALL)
CODE_SPAN = re.compile(r"`[^`\n]*`")
COMMENT = re.compile(r"<!--.*?-->", re.DOTALL)
HEADING = re.compile(r"^#{1,6}\s+(.+?)\s*#*\s*$", re.MULTILINE)


def _prose(text: str) -> str:
    """Markdown without code blocks, code spans and comments (no links live there)."""
    return CODE_SPAN.sub("", FENCE.sub("", COMMENT.sub("", text)))


def _github_slug(heading: str) -> str:
    text = CODE_SPAN.sub(lambda m: m.group(0).strip("`"), heading).lower()
    return "".join(c for c in text if c.isalnum() or c in "_- ").replace(" ", "-")


def _mkdocs_slug(heading: str) -> str:
    from markdown.extensions.toc import slugify

    return slugify(CODE_SPAN.sub(lambda m: m.group(0).strip("`"), heading), "-")


def _anchors(path: Path, slug, duplicate: str) -> set[str]:
    """Every heading id of a Markdown file under one slug rule (repeats get a counter)."""
    seen: Counter[str] = Counter()
    anchors = set()
    for heading in HEADING.findall(FENCE.sub("", path.read_text(encoding="utf-8"))):
        base = slug(heading)
        anchors.add(base if not seen[base] else f"{base}{duplicate}{seen[base]}")
        seen[base] += 1
    return anchors


def _broken_links(source: Path, root: Path = ROOT) -> list[str]:
    broken = []
    for target in LINK.findall(_prose(source.read_text(encoding="utf-8"))):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):  # https:, mailto:
            continue
        file_part, _, anchor = target.partition("#")
        path = (source.parent / file_part).resolve() if file_part else source
        where = f"{source.relative_to(root)}: {target}"
        if not path.exists():
            broken.append(f"{where} (no such file)")
            continue
        if not anchor:
            continue
        if path.suffix != ".md":
            broken.append(f"{where} (an anchor into a file that is not Markdown)")
            continue
        # GitHub renders every page; the site renders those under docs/ with its own ids.
        needs = [("GitHub", _github_slug, "-")]
        if source != README:
            needs.append(("mkdocs", _mkdocs_slug, "_"))
        for renderer, slug, duplicate in needs:
            if anchor not in _anchors(path, slug, duplicate):
                broken.append(f"{where} (no heading with this id on {renderer})")
    return broken


def test_every_relative_link_resolves():
    sources = [README, *sorted(DOCS.rglob("*.md"))]
    broken = [link for source in sources for link in _broken_links(source)]
    assert not broken, "broken links:\n" + "\n".join(broken)


def test_the_link_checker_sees_a_broken_anchor_and_a_missing_file(tmp_path):
    page = tmp_path / "page.md"
    page.write_text(
        "# A heading\n\n[ok](#a-heading) [bad](#nothing) [gone](gone.md) `[code](x.md)`\n"
    )
    broken = _broken_links(page, root=tmp_path)
    assert len(broken) == 3  # #nothing on both renderers, and gone.md
    assert any("gone.md" in b for b in broken)


# --- commands --------------------------------------------------------------------------------


def _command_paths(command, prefix: str = "dsmarl") -> list[str]:
    paths = []
    for name, sub in sorted(getattr(command, "commands", {}).items()):
        paths.append(f"{prefix} {name}")
        paths += _command_paths(sub, f"{prefix} {name}")
    return paths


def test_every_command_is_in_the_cli_page_and_in_a_written_page():
    commands = _command_paths(typer.main.get_command(app))
    assert "dsmarl spec validate" in commands and "dsmarl train" in commands
    cli_page = (DOCS / "cli.md").read_text(encoding="utf-8")
    written = "\n".join(
        p.read_text(encoding="utf-8") for p in [README, *_pages()] if p not in GENERATED
    )
    for command in commands:
        pattern = re.compile(r"\b" + r"\s+".join(map(re.escape, command.split())) + r"\b")
        assert pattern.search(cli_page), f"{command} is not in docs/cli.md; run {REGENERATE}"
        assert pattern.search(written), f"{command} is documented only in the generated docs/cli.md"


# --- the README ------------------------------------------------------------------------------


def test_readme_is_short_and_keeps_the_quick_start():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    assert (
        'pip install -e ".[dev]" && dsmarl reproduce table1 --budget smoke --jobs 2\npytest\n'
        in text
    )


def test_readme_table1_is_the_committed_report_s():
    table = [
        line for line in README.read_text(encoding="utf-8").splitlines() if line.startswith("| ")
    ]
    table1 = table[: next(i for i, line in enumerate(table) if "DS-MATD3" in line) + 1]
    assert table1[0].startswith("| Algorithm |") and len(table1) >= 9
    report = TABLE1_REPORT.read_text(encoding="utf-8").splitlines()
    stale = [line for line in table1 if line not in report]
    assert not stale, (
        "README.md's Table I is not the one in docs/results/paper/table1/report.md; copy the "
        f"report's table into the README. Rows not in the report: {stale}"
    )


def test_readme_mpe_table_is_the_committed_report_s():
    lines = README.read_text(encoding="utf-8").splitlines()
    start = next(
        i for i, line in enumerate(lines) if line.startswith("## ") and "simple_spread" in line
    )
    end = next(i for i in range(start + 1, len(lines)) if lines[i].startswith("## "))
    table = [line for line in lines[start:end] if line.startswith("| ")]
    if not MPE_REPORT.exists():
        assert not table, "README.md shows a simple_spread table, but there is no report"
        return
    assert table and table[0].startswith("| Algorithm |")
    report = MPE_REPORT.read_text(encoding="utf-8").splitlines()
    stale = [line for line in table if line not in report]
    assert not stale, (
        "README.md's simple_spread table is not the one in "
        f"docs/results/published/mpe-spread/report.md; copy it again. Rows not in the report: {stale}"
    )


# --- facts, not history ----------------------------------------------------------------------

HISTORY = re.compile(
    r"\b(?:"
    r"sessions?"
    r"|(?:earlier|previous|former|older) (?:machines?|sessions?|versions?|releases?|commits?)"
    r"|(?:earlier|previous) runs? of this work"
    r"|first build"
    r"|before this change"
    r"|(?:in every run|runs?|measured|tried|seen) so far"
    r"|no longer|nowadays|right now|for now|until now|as of (?:today|now|this writing)"
    r"|(?:has|have|is|was) since|since then|at the time|the default (?:then|before|was)"
    r"|(?:was|were) the default|used to be"
    r"|issue #?\d+"
    r")\b",
    re.IGNORECASE,
)


def test_no_sentence_tells_the_project_s_history():
    found = []
    for path in [README, *_pages()]:
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for match in HISTORY.finditer(line):
                found.append(
                    f"{path.relative_to(ROOT)}:{number}: {match.group(0)!r} in {line.strip()!r}"
                )
    assert not found, "the docs speak of the project's history:\n" + "\n".join(found)


@pytest.mark.parametrize(
    ("text", "flagged"),
    [
        ("the earlier sessions' 2-core machine", True),
        ("on the earlier machine", True),
        ("in the previous run of this work", True),
        ("in every run so far", True),
        ("the default before", True),
        ("latest.pt and previous.pt (the one before it)", False),
        ("a rule written before any of its runs", False),
        ("the wall time up to its last checkpoint", False),
    ],
)
def test_the_history_check_flags_history_and_not_the_checkpoint_names(text, flagged):
    assert bool(HISTORY.search(text)) is flagged
