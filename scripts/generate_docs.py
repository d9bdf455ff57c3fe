"""Write the generated parts of the docs from the code, or check that they are current.

    python scripts/generate_docs.py           # rewrite them
    python scripts/generate_docs.py --check   # exit 1, naming the stale pages

docs/cli.md is typer's Markdown for the `dsmarl` app (what `typer dsmarl.cli utils docs` writes);
docs/spec-reference.md is `dsmarl.spec.reference.spec_reference()`. Every page may also copy a
file, or a region of one, between two markers, so that it reads the same on the forge and on
the site and cannot drift from the file:

    <!-- include: examples/keepout/keepout.py:plugin -->
    ...the file's text (a fenced block, for a file that is not Markdown)...
    <!-- end include -->

A region NAME of a file lies between the comment lines `--8<-- [start:NAME]` and
`--8<-- [end:NAME]`. tests/test_docs.py runs the check, so a command, option, spec field or
included file cannot change without its page.
"""

from __future__ import annotations

import argparse
import re
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLI_PAGE = ROOT / "docs" / "cli.md"
SPEC_PAGE = ROOT / "docs" / "spec-reference.md"
COMMAND = "python scripts/generate_docs.py"
NOTICE = (
    "<!-- Generated from the Typer app in dsmarl/cli/ by `python scripts/generate_docs.py`;\n"
    "do not edit by hand (tests/test_docs.py fails when this page and the app differ). -->\n"
)


def cli_page() -> str:
    """Every command, argument and option of `dsmarl`, as typer's docs generator writes them."""
    import typer
    from typer.cli import get_docs_for_click
    from typer.core import MARKUP_MODE_KEY

    from dsmarl.cli import app

    command = typer.main.get_command(app)
    context = typer.Context(command)
    context.ensure_object(dict)
    context.obj[MARKUP_MODE_KEY] = app.rich_markup_mode
    docs = get_docs_for_click(obj=command, ctx=context, name="dsmarl", title="Command line")
    title, _, body = docs.strip().partition("\n")
    return f"{title}\n\n{NOTICE}{body}\n"


def spec_page() -> str:
    from dsmarl.spec.reference import spec_reference

    return spec_reference()


INCLUDE = re.compile(
    r"^<!-- include: (?P<target>\S+) -->\n(?P<body>.*?)^<!-- end include -->$",
    re.DOTALL | re.MULTILINE,
)
FENCE = {".py": "python", ".yaml": "yaml", ".yml": "yaml", ".toml": "toml", ".sh": "bash"}


def included_text(target: str) -> str:
    """The text that `<!-- include: target -->` stands for: a file, or `file:region`."""
    path, _, region = target.partition(":")
    text = (ROOT / path).read_text(encoding="utf-8")
    if region:
        start = re.search(rf"^.*--8<-- \[start:{re.escape(region)}\].*\n", text, re.MULTILINE)
        end = re.search(rf"^.*--8<-- \[end:{re.escape(region)}\].*$", text, re.MULTILINE)
        if start is None or end is None:
            raise ValueError(f"{path} has no region {region!r}")
        text = textwrap.dedent(text[start.end() : end.start()]).strip("\n") + "\n"
    if Path(path).suffix == ".md":
        return text if text.endswith("\n") else text + "\n"
    return f"```{FENCE.get(Path(path).suffix, '')}\n{text.rstrip()}\n```\n"


def with_includes(page: str) -> str:
    """A page with every include block's body rewritten from its file."""

    def rewrite(match: re.Match) -> str:
        target = match["target"]
        return f"<!-- include: {target} -->\n{included_text(target)}<!-- end include -->"

    return INCLUDE.sub(rewrite, page)


def included_pages() -> dict[Path, str]:
    """Every page of docs/ and the README that includes a file, as it should read."""
    candidates = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    return {
        path: with_includes(text)
        for path in candidates
        if "<!-- include: " in (text := path.read_text(encoding="utf-8"))
    }


def pages() -> dict[Path, str]:
    return {CLI_PAGE: cli_page(), SPEC_PAGE: spec_page(), **included_pages()}


def stale_pages() -> list[Path]:
    """The generated pages whose committed text differs from what the code generates."""
    return [
        path
        for path, text in pages().items()
        if not path.exists() or path.read_text(encoding="utf-8") != text
    ]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check; exit 1 if stale")
    args = parser.parse_args()
    if args.check:
        stale = stale_pages()
        for path in stale:
            print(f"{path.relative_to(ROOT)} is stale; run {COMMAND}", file=sys.stderr)
        return 1 if stale else 0
    for path, text in pages().items():
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
