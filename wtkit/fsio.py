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


def _atomic(path: Path, writer: Callable[[IO[bytes]], None], fsync: bool = True) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # the permissions of a plain open(), not mkstemp's 0600
        with os.fdopen(fd, "wb") as fh:
            writer(fh)
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, fsync: bool = True) -> Iterator[IO[bytes]]:
    """A binary file to write in a ``with`` block; it replaces ``path`` atomically when the block succeeds.

    For outputs too large to build in memory (written in pieces); on an error the target is untouched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())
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
    The temporary file is named from the process id and a counter and written with bare system
    calls (one small file costs ~0.1 ms instead of ~0.4 ms through ``tempfile``); a name left
    behind by an earlier process with the same id falls back to ``tempfile``.
    """
    path = Path(path)
    view = memoryview(data)  # TypeError for non-bytes before anything is created
    tmp = os.path.join(path.parent, f".{path.name}.{os.getpid()}-{next(_TMP_COUNTER)}.tmp")
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(tmp, flags, 0o666)  # the umask applies, as for a plain open()
    except FileNotFoundError:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(tmp, flags, 0o666)
    except FileExistsError:
        return _atomic(path, lambda fh: fh.write(view), fsync=fsync)
    try:
        try:
            while view:
                view = view[os.write(fd, view) :]
            if fsync:
                os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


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
