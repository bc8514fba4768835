"""Reading the JSON files of an evaluation (COCO instances, COCO results): fast, one-line errors."""

from __future__ import annotations

import contextlib
import gc
import json
from collections.abc import Iterator
from pathlib import Path

from wtkit.errors import DataError


@contextlib.contextmanager
def gc_paused() -> Iterator[None]:
    """Pause Python's cyclic garbage collector while many small objects are allocated.

    Parsing a large JSON file or building hundreds of thousands of annotation dicts otherwise
    triggers repeated full collections (2-3x slower); the previous state is restored on exit.
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def read_json(path: Path, what: str) -> object:
    """The parsed JSON of ``path``; a missing or unreadable file is a one-line DataError naming ``what``."""
    try:
        with open(path, "rb") as fh, gc_paused():
            return json.load(fh)
    except FileNotFoundError:
        raise DataError(f"{path}: {what} not found") from None
    except (OSError, ValueError) as exc:
        raise DataError(f"{path}: not a valid JSON file ({exc})") from None
