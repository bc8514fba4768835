"""Writing a benchmark's JSON result: paths relative to the repository root, never a machine's own.

Every script in ``benchmarks/`` writes its result through :func:`write_results`. Paths named in a
result go through :func:`repo_path`: a path inside the repository becomes relative to its root
(``weights/wtkit-yolov5s-turbine.pt``); a path outside it (a temporary folder, another disk) keeps
only its file name, as ``<outside the repository>/NAME``. :func:`write_results` applies the same to
any string value that is an absolute path, so a path a script forgot to convert is not recorded
either.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
"""The repository root."""

OUTSIDE = "<outside the repository>"

_ABSOLUTE = re.compile(r"^(/|~|[A-Za-z]:[\\/]|\\\\)")


def is_absolute_path(text: str) -> bool:
    """Whether ``text`` looks like an absolute path of some machine (POSIX, home, Windows drive or UNC)."""
    return bool(_ABSOLUTE.match(text))


def repo_path(path: str | os.PathLike | None) -> str | None:
    """``path`` relative to the repository root (POSIX separators); a relative path is taken
    relative to the current folder first. Outside the repository: ``<outside the repository>/NAME``."""
    if path is None:
        return None
    p = Path(os.path.expanduser(os.fspath(path))).resolve()
    try:
        return p.relative_to(ROOT).as_posix() or "."
    except ValueError:
        return f"{OUTSIDE}/{p.name}"


def relative_paths(obj: Any) -> Any:
    """A copy of a JSON-like ``obj`` whose absolute-path strings went through :func:`repo_path`."""
    if isinstance(obj, dict):
        return {k: relative_paths(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [relative_paths(v) for v in obj]
    if isinstance(obj, str) and is_absolute_path(obj):
        return repo_path(obj)
    return obj


def write_results(path: str | os.PathLike, result: dict[str, Any]) -> Path:
    """Write ``result`` as indented JSON to ``path`` atomically, paths made relative; return the path."""
    from wtkit.fsio import atomic_write_json

    return atomic_write_json(path, relative_paths(result))
