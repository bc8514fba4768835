"""Writing RGB ``(H, W, 3)`` uint8 frames as a video: MP4 (OpenCV, ``mp4v``) or GIF (Pillow), atomically.

The last frame is held (about a second by default); a GIF's palettes keep the colours the frames
draw with (:data:`~wtkit.viz.video_frames.DRAWING_COLOURS`) exact.
"""

from __future__ import annotations

import contextlib
import functools
import itertools
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from wtkit.errors import ConfigError
from wtkit.fsio import atomic_open
from wtkit.viz.video_frames import DRAWING_COLOURS

VIDEO_FORMATS = ("mp4", "gif")
DEFAULT_FPS = 2.0
"""Frames per second: the env's ``render_fps``, one frame per action (2 s of flight each)."""
HOLD_S = 1.0
"""How long the last frame (with the outcome) is held."""
_FOURCC = "mp4v"
_TMP_COUNTER = itertools.count()


def hold_frames(fps: float = DEFAULT_FPS, hold_s: float = HOLD_S) -> int:
    """How many extra copies of the last frame hold it for ``hold_s`` seconds (at least 1)."""
    return max(1, int(round(fps * hold_s)))


def check_video_format(fmt: str) -> str:
    """Refuse a format this machine cannot write, before any work: ``fmt`` unchanged.

    Raises:
        ConfigError: not one of :data:`VIDEO_FORMATS`, no MP4 encoder in this OpenCV build, or no Pillow for GIF.
    """
    if fmt not in VIDEO_FORMATS:
        raise ConfigError(f"video_format: {fmt!r} is not a video format (expected {' or '.join(VIDEO_FORMATS)})")
    if fmt == "gif":
        try:
            import PIL.Image  # noqa: F401
        except ImportError:
            raise ConfigError("video_format: gif needs Pillow (pip install pillow), or use mp4") from None
    elif not _mp4_works():
        raise ConfigError(f"video_format: this OpenCV build cannot write MP4 ({_FOURCC!r} codec); use gif")
    return fmt


@functools.lru_cache(maxsize=1)
def _mp4_works() -> bool:
    """Whether OpenCV writes a two-frame ``mp4v`` MP4 that it can read back (tried once per process)."""
    with tempfile.TemporaryDirectory() as folder:
        probe = os.path.join(folder, "probe.mp4")
        frames = [np.zeros((16, 16, 3), np.uint8), np.full((16, 16, 3), 255, np.uint8)]
        return _encode_mp4(probe, frames, 2.0) and _mp4_frame_count(probe) == 2


def _encode_mp4(path: str, frames: Sequence[np.ndarray], fps: float) -> bool:
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*_FOURCC), float(fps), (w, h))
    if not writer.isOpened():
        return False
    try:
        for f in frames:
            writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    finally:
        writer.release()
    return True


def _mp4_frame_count(path: str) -> int:
    cap = cv2.VideoCapture(path)
    try:
        return int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else -1
    finally:
        cap.release()


def write_video(
    path: str | os.PathLike,
    frames: Sequence[np.ndarray],
    fps: float = DEFAULT_FPS,
    hold_s: float = HOLD_S,
    fmt: str | None = None,
) -> Path:
    """Write RGB frames as a video, the last one held ``hold_s`` seconds; atomically; returns the path.

    Args:
        path: the video file (its folder is created).
        frames: RGB ``(H, W, 3)`` uint8 frames of one size.
        fps: frames per second.
        hold_s: how long the last frame stays (MP4: :func:`hold_frames` extra copies of it; GIF:
            one frame shown that much longer).
        fmt: ``mp4`` or ``gif``; default: from the file's suffix.

    Raises:
        ConfigError: a format this machine cannot write.
        ValueError: no frames, or frames of different sizes.
    """
    path = Path(path)
    fmt = check_video_format(fmt or path.suffix.lstrip(".").lower())
    if not frames:
        raise ValueError("write_video: no frames")
    shape = frames[0].shape
    if len(shape) != 3 or shape[2] != 3 or any(f.shape != shape for f in frames):
        raise ValueError(f"write_video: frames must be (H, W, 3) of one size, got {sorted({f.shape for f in frames})}")
    hold = hold_frames(fps, hold_s)
    if fmt == "gif":
        return _write_gif(path, frames, fps, hold)
    return _write_mp4(path, frames, fps, hold)


def _gif_frame(frame: np.ndarray) -> Any:
    """A 256-colour image of ``frame`` whose palette keeps the drawing colours exact.

    A palette fitted to the whole frame alone merges colours of small areas (the drone's red dot
    becomes a shade of the edge's magenta): the drawing colours are reserved first, the rest of the
    palette is fitted to the image.
    """
    from PIL import Image

    im = Image.fromarray(np.ascontiguousarray(frame, dtype=np.uint8))
    fitted = im.quantize(256 - len(DRAWING_COLOURS), method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
    colours = [c for rgb in DRAWING_COLOURS for c in rgb] + list(fitted.getpalette() or [])
    palette = Image.new("P", (1, 1))
    palette.putpalette((colours + [0] * 768)[:768])
    return im.quantize(palette=palette, dither=Image.Dither.NONE)


def _write_gif(path: Path, frames: Sequence[np.ndarray], fps: float, hold: int) -> Path:
    ms = int(round(1000.0 / fps))
    images = [_gif_frame(f) for f in frames]
    durations = [ms] * (len(images) - 1) + [ms * (1 + hold)]
    with atomic_open(path) as fh:
        images[0].save(fh, format="GIF", save_all=True, append_images=images[1:], duration=durations, loop=0)
    return path


def _write_mp4(path: Path, frames: Sequence[np.ndarray], fps: float, hold: int) -> Path:
    # OpenCV picks the container from the file name: the temporary keeps the .mp4 suffix
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = os.path.join(path.parent, f".{path.name}.{os.getpid()}-{next(_TMP_COUNTER)}.tmp{path.suffix}")
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))  # the umask's permissions
    try:
        expected = len(frames) + hold
        if not _encode_mp4(tmp, [*frames, *[frames[-1]] * hold], fps):
            raise ConfigError(f"video_format: this OpenCV build cannot write MP4 ({_FOURCC!r} codec); use gif")
        got = _mp4_frame_count(tmp)
        if got != expected:
            raise OSError(f"{path}: the MP4 written reads back as {got} frames, expected {expected}")
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


__all__ = [
    "DEFAULT_FPS",
    "HOLD_S",
    "VIDEO_FORMATS",
    "check_video_format",
    "hold_frames",
    "write_video",
]
