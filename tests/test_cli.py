import subprocess
import sys

from typer.testing import CliRunner

from dsmarl import __version__
from dsmarl.cli import app

runner = CliRunner()


def test_version():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.output.strip() == f"dsmarl {__version__}"


def test_help_lists_the_commands():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    assert "spec" in result.output


def test_no_arguments_shows_help():
    result = runner.invoke(app, [])
    assert "Usage" in result.output


def test_spec_help():
    result = runner.invoke(app, ["spec", "--help"])
    assert result.exit_code == 0
    for command in ("validate", "show", "schema"):
        assert command in result.output


def test_console_script_is_installed():
    result = subprocess.run(
        [sys.executable, "-m", "dsmarl", "--version"], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    assert __version__ in result.stdout


def test_help_shows_every_default_and_no_metavar_on_flags():
    import re

    result = subprocess.run(
        [sys.executable, "-m", "dsmarl", "train", "--help"],
        capture_output=True, text=True, env={**__import__("os").environ, "COLUMNS": "200"},
    )  # fmt: skip
    assert "[default: runs/NAME-sSEED]" in result.stdout
    assert "[default: free cores; on --resume, the run's]" in result.stdout
    resume = next(line for line in result.stdout.splitlines() if "--resume" in line)
    assert "<bool>" not in resume
    assert not re.search(r"\w \.\s", result.stdout)  # no help text cut short by eaten markup
