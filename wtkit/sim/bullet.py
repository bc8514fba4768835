"""pybullet, loaded on first use and without the build-time banner its C module prints.

The simulator and the drone load it through here when they first need it (the world builder imports
it inside its functions, once a simulator exists), so importing ``wtkit.sim`` or anything above it
loads no pybullet.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from typing import Any


@contextlib.contextmanager
def quiet_c_output() -> Iterator[None]:
    """Send what C code writes to file descriptors 1 and 2 to /dev/null for the block.

    pybullet's module initialisation prints ``pybullet build time: ...``; library code prints
    nothing. Python-level output is flushed before and is not affected afterwards.
    """
    saved: list[tuple[int, int]] = []
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        devnull = os.open(os.devnull, os.O_WRONLY)
    except (OSError, ValueError, AttributeError):
        yield
        return
    try:
        for fd in (1, 2):
            with contextlib.suppress(OSError):
                saved.append((fd, os.dup(fd)))
                os.dup2(devnull, fd)
        yield
    finally:
        with contextlib.suppress(OSError, AttributeError):
            import ctypes

            ctypes.CDLL(None).fflush(None)  # C stdio buffers still holding the banner
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


def load_pybullet() -> Any:
    """pybullet, imported on first use (it loads a large module); call inside :func:`quiet_c_output`."""
    import pybullet

    return pybullet


def import_pybullet() -> Any:
    """pybullet, imported without the build-time banner its C module prints on first import."""
    loaded = sys.modules.get("pybullet")
    if loaded is not None:
        return loaded
    with quiet_c_output():
        return load_pybullet()
