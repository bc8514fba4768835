"""The ``wtkit`` command line. Each command lives in its own module of this package.

Only this package imports typer and rich. A command parses options, builds one frozen config,
calls one library function and presents the result; :class:`~wtkit.errors.WtkitError` becomes
one red line and exit code 2.
"""

from wtkit.cli import detect as _detect  # noqa: F401  (each module registers its commands)
from wtkit.cli import eval as _eval  # noqa: F401
from wtkit.cli import export as _export  # noqa: F401
from wtkit.cli import gen as _gen  # noqa: F401
from wtkit.cli import policy as _policy  # noqa: F401
from wtkit.cli import real as _real  # noqa: F401
from wtkit.cli import train as _train  # noqa: F401
from wtkit.cli._app import app

__all__ = ["app"]
