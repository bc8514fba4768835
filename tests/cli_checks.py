"""Checks shared by the CLI tests: run a command, and assert a one-line refusal."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from wtkit.cli import app

runner = CliRunner()


def run(*args: str | Path):
    """``wtkit ARGS`` through typer's test runner."""
    return runner.invoke(app, [str(a) for a in args])


def one_error_line(result, *needles: str) -> str:
    """The command refused: exit code 2, no traceback, one ``error:`` line holding every needle."""
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    assert "Traceback" not in result.output
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.output
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def never(name: str):
    """A stand-in for work that a refused command must not reach."""

    def called(*args, **kwargs):
        raise AssertionError(f"{name} was reached: the bad input should have been refused before the work")

    return called
