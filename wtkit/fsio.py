"""Atomic file output: write to a temporary file in the same folder, then rename.

A reader never sees a half-written file, and a job killed mid-write leaves either the old file
or no file, never a truncated one.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import logging
import os
import re
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

logger = logging.getLogger(__name__)

_TMP_COUNTER = itertools.count()
_OPEN_TEMPS: set[str] = set()  # temporaries this process is writing now (never stale)
_PID_TEMP = re.compile(r"^\..+\.(\d+)-\d+\.tmp$")  # _open_temp's ".<name>.<pid>-<n>.tmp"
_MKSTEMP_TEMP = re.compile(r"^\..+\.[a-z0-9_]{8}\.tmp$")  # its tempfile.mkstemp fallback
STALE_TEMP_AGE_S = 1800.0
"""Age (seconds since the last write) after which a temporary without a process id is stale."""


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
    key = os.path.abspath(tmp)
    _OPEN_TEMPS.add(key)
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
    finally:
        _OPEN_TEMPS.discard(key)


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


def check_writable(path: str | os.PathLike, *, is_dir: bool, field: str) -> Path:
    """Refuse, before any work, an output path that cannot be written; nothing is created.

    The path's first existing ancestor must be a folder that this process can write in (and
    ``path`` itself, if it exists, a folder when ``is_dir`` and a file otherwise): an output under
    a regular file or in a read-only folder is reported now, not after the work that would have
    filled it.

    Args:
        path: the output file (``is_dir=False``) or folder (``is_dir=True``); a folder need not exist.
        field: the option or config field named in the error (``--json-out``).

    Raises:
        ConfigError: one line naming ``field``, the path and the reason.
    """
    from wtkit.errors import ConfigError

    if os.fspath(path) == "":
        raise ConfigError(f"{field}: empty path (expected a {'folder' if is_dir else 'file'} path)")
    path = Path(path).expanduser()
    try:
        if path.exists():
            if is_dir and not path.is_dir():
                raise ConfigError(f"{field}: {path} exists and is not a folder")
            if not is_dir and path.is_dir():
                raise ConfigError(f"{field}: {path} is a folder (expected a file path)")
        folder = Path(os.path.abspath(path if is_dir else path.parent))
        while not folder.exists() and not folder.is_symlink():
            folder = folder.parent
        if not folder.is_dir():
            what = "a file, not a folder" if folder.is_file() else "not a folder"
            raise ConfigError(f"{field}: cannot write {path}: {folder} is {what}")
    except OSError as exc:  # a name too long, a folder that cannot be searched
        raise ConfigError(f"{field}: cannot write {path} ({exc.strerror or exc})") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{field}: cannot write {path}: folder {folder} is not writable")
    return path


_RUN_NAME = re.compile(r"[\w.-]+")


def check_run_name(name: str, field: str = "name") -> str:
    """``name`` when it is one plain folder name (letters, digits, ``_``, ``-``, ``.``; not ``.``/``..``).

    Raises:
        ConfigError: a path, an empty name or a name like ``..``.
    """
    from wtkit.errors import ConfigError

    if not _RUN_NAME.fullmatch(name) or name in (".", ".."):
        raise ConfigError(
            f"{field}: {name!r} (expected letters, digits, '_', '-' or '.', not a folder name like '..')"
        )
    return name


def next_run_dir(project: str | os.PathLike, name: str = "exp", exist_ok: bool = False) -> Path:
    """The run folder ``project/name``; when it exists (and not ``exist_ok``), the first free of
    ``project/name2``, ``name3``, …  Nothing is created."""
    base = Path(project) / name
    if exist_ok or not base.exists():
        return base
    n = 2
    while (Path(project) / f"{name}{n}").exists():
        n += 1
    return Path(project) / f"{name}{n}"


def is_temp_file(path: Path) -> bool:
    """True for the temporary files this module creates (to clean them up after a kill)."""
    return path.name.startswith(".") and path.name.endswith(".tmp")


def _pid_alive(pid: int) -> bool:
    """Whether a process with this id exists (on this machine)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by another user
        return True
    except OSError:  # unknown: keep the file
        return True
    return True


def remove_stale_temps(
    folder: str | os.PathLike, recursive: bool = False, max_age_s: float = STALE_TEMP_AGE_S
) -> list[Path]:
    """Delete the temporary files of this module that a killed writer left in ``folder``.

    A temporary is stale when its writer cannot still be writing it:

    * ``.<name>.<pid>-<n>.tmp`` (the usual name): the process ``pid`` no longer exists, or it is
      this process and the file is not one this process is writing now (a process id reused
      after a kill, as in a restarted container);
    * ``.<name>.<random>.tmp`` (the ``tempfile.mkstemp`` fallback, no process id): last written
      more than ``max_age_s`` seconds ago.

    Temporaries of a live writer (another process saving into the same folder) are kept; other
    files are never touched. Call it when a job starts or resumes on its output folder. Process
    ids are this machine's: a folder written by jobs on two machines at once (a network file
    system) cannot be told apart and should not be cleaned while the other job runs.

    Args:
        folder: the folder to clean (a missing folder is nothing to clean).
        recursive: also clean its sub-folders.
        max_age_s: the age after which a fallback-named temporary is stale.

    Returns:
        The files deleted.
    """
    root = Path(folder)
    if not root.is_dir():
        return []
    if recursive:
        names = [Path(d) / f for d, _dirs, files in os.walk(root) for f in files if f.endswith(".tmp")]
    else:
        names = [p for p in root.iterdir() if p.name.endswith(".tmp")]
    now = time.time()
    removed: list[Path] = []
    for path in sorted(names):
        name = path.name
        match = _PID_TEMP.match(name)
        if match is not None:
            pid = int(match.group(1))
            if pid == os.getpid():
                stale = os.path.abspath(path) not in _OPEN_TEMPS
            else:
                stale = not _pid_alive(pid)
        elif _MKSTEMP_TEMP.match(name) is not None:
            try:
                stale = now - path.stat().st_mtime > max_age_s
            except OSError:
                continue
        else:
            continue
        if not stale:
            continue
        try:
            path.unlink()
        except FileNotFoundError:
            continue
        except OSError as exc:
            logger.warning("cannot delete the stale temporary file %s (%s)", path, exc.strerror or exc)
            continue
        removed.append(path)
        logger.info("deleted the stale temporary file %s", path)
    return removed
