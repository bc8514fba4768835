"""The Typer application object and the helpers every command shares."""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable
from typing import Any, TypeVar

import typer
from rich.console import Console
from rich.logging import RichHandler
from rich.text import Text

from wtkit import __version__
from wtkit.errors import WtkitError

F = TypeVar("F", bound=Callable[..., Any])

# Markup off: file names, option values and class names are printed as they are ("[/x]" and
# "[min, max]" stay literal). Styling goes through ``style=`` or ``rich.text.Text``, never markup.
console = Console(markup=False)
err_console = Console(stderr=True, markup=False)

app = typer.Typer(
    name="wtkit",
    help="Autonomous UAV inspection of wind turbines: synthetic data, detection, evaluation, DQN policies.",
    rich_markup_mode="rich",
    context_settings={"help_option_names": ["-h", "--help"]},
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        console.print(f"wtkit {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Show the version."),
    verbose: bool = typer.Option(False, "--verbose", "-v", help="Show library log messages (INFO)."),
) -> None:
    """wtkit command line."""
    setup_logging(logging.INFO if verbose else logging.WARNING)


def setup_logging(level: int) -> None:
    """Route the library's ``logging`` through rich on stderr (idempotent)."""
    root = logging.getLogger("wtkit")
    root.setLevel(min(level, logging.INFO))
    if not any(isinstance(h, RichHandler) for h in root.handlers):
        handler = RichHandler(console=err_console, show_path=False, show_time=False, markup=False)
        root.addHandler(handler)
    for h in root.handlers:
        h.setLevel(level)
    root.propagate = False


def fail(message: str) -> typer.Exit:
    """Print one red error line and return the exit (code 2) to raise.

    The message is plain text: brackets, backslashes and anything else in it are shown as they are.
    """
    line = Text.assemble(("error:", "bold red"), " ", message.strip().replace("\n", " "))
    err_console.print(line, highlight=False, soft_wrap=True)
    return typer.Exit(code=2)


def os_error_message(exc: OSError) -> str:
    """``"<file>: <reason>"`` for an ``OSError`` (both file names of a failed rename)."""
    reason = exc.strerror or str(exc)
    names = [str(n) for n in (exc.filename, exc.filename2) if n is not None]
    return f"{' -> '.join(names)}: {reason}" if names else reason


def handles_errors(func: F) -> F:
    """Decorator for commands: a ``WtkitError`` becomes one red line and exit code 2.

    So does an ``OSError`` the checks did not foresee (a disk that fills up, a file that vanished,
    a folder made read-only during the run): one line naming the file and the system's reason.
    """

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except WtkitError as exc:
            raise fail(str(exc)) from None
        except OSError as exc:
            raise fail(os_error_message(exc)) from None

    return wrapper  # type: ignore[return-value]
