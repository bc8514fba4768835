"""Atomic file output: write to a temporary file in the same folder, then rename.

A reader never sees a half-written file, and a job killed mid-write leaves either the old file
or no file, never a truncated one.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

_TMP_COUNTER = itertools.count()


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_TEMP_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)


def _open_temp(path: Path) -> tuple[int, str]:
    """A new temporary file beside ``path`` (its folder created if needed): ``(fd, name)``.

    Named from the process id and a counter and opened with one system call, with the permissions
    of a plain ``open()`` (the umask applies); ~0.1 ms instead of ~0.4 ms through ``tempfile``. A
    name left behind by an earlier process with the same id falls back to ``tempfile.mkstemp``.
    """
    tmp = os.path.join(path.parent, f".{path.name}.{os.getpid()}-{next(_TMP_COUNTER)}.tmp")
    try:
        try:
            return os.open(tmp, _TEMP_FLAGS, 0o666), tmp
        except FileNotFoundError:
            path.parent.mkdir(parents=True, exist_ok=True)
            return os.open(tmp, _TEMP_FLAGS, 0o666), tmp
    except FileExistsError:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.fchmod(fd, 0o666 & ~_umask())  # the permissions of a plain open(), not mkstemp's 0600
        return fd, tmp


def _atomic(path: Path, writer: Callable[[IO[bytes]], None], fsync: bool = True) -> Path:
    with atomic_open(path, fsync=fsync) as fh:
        writer(fh)
    return Path(path)


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, fsync: bool = True) -> Iterator[IO[bytes]]:
    """A binary file to write in a ``with`` block; it replaces ``path`` atomically when the block succeeds.

    For outputs too large to build in memory (written in pieces); on an error the target is untouched.
    """
    path = Path(path)
    fd, tmp = _open_temp(path)
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes, fsync: bool = True) -> Path:
    """Write ``data`` to ``path`` atomically and return the path.

    ``fsync=False`` skips flushing to disk before the rename: still atomic for a killed process
    (the data is in the OS page cache), not for a machine crash; much faster for many small files.
    """
    view = memoryview(data)  # TypeError for non-bytes before anything is created
    return _atomic(Path(path), lambda fh: fh.write(view), fsync=fsync)


def atomic_write_text(path: str | os.PathLike, text: str, fsync: bool = True) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically and return the path."""
    return atomic_write_bytes(path, text.encode("utf-8"), fsync=fsync)


def atomic_write_json(path: str | os.PathLike, obj: Any, indent: int | None = 2, fsync: bool = True) -> Path:
    """Serialise ``obj`` as JSON (keys kept in insertion order) and write it atomically."""
    return atomic_write_text(path, json.dumps(obj, indent=indent) + "\n", fsync=fsync)


def atomic_torch_save(path: str | os.PathLike, obj: Any) -> Path:
    """``torch.save`` to ``path`` atomically (torch is imported lazily)."""
    import torch

    return _atomic(Path(path), lambda fh: torch.save(obj, fh))


def is_temp_file(path: Path) -> bool:
    """True for the temporary files this module creates (to clean them up after a kill)."""
    return path.name.startswith(".") and path.name.endswith(".tmp")
