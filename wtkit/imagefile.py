"""Image files: their size in pixels read from the header, and whether they were cut short.

:func:`image_size` gives the size an image has once OpenCV loads it without decoding the pixels;
:func:`check_image_complete` refuses a JPEG or PNG whose end is missing (an interrupted copy or
download), which OpenCV would decode without an error. Both raise :class:`~wtkit.errors.DataError`
naming the file.
"""

from __future__ import annotations

import functools
import os
import struct
import warnings
from collections.abc import Iterator

from wtkit.errors import DataError

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_TAIL_BYTES = 1024  # check_image_complete looks for the end marker in this many last bytes first


def image_size(path: str | os.PathLike) -> tuple[int, int]:
    """Width and height in pixels of an image as OpenCV loads it (a JPEG's EXIF orientation applied).

    PNG, JPEG, BMP and GIF are opened lazily with Pillow, which reads the header and not the pixels;
    a JPEG's EXIF orientation 5-8 swaps width and height (a PNG's ``eXIf`` chunk is not read). Other
    formats (TIFF, WebP), and a header Pillow refuses, fall back to a full ``cv2.imread``. Results
    are cached per (path, mtime, size).

    Raises:
        DataError: the file is missing, cut short inside its header (named as truncated, as
            :func:`check_image_complete` does) or not a readable image.
    """
    p = os.fspath(path)
    try:
        st = os.stat(p)
    except OSError:
        raise DataError(f"{p}: image not found") from None
    return _image_size_cached(p, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=1 << 16)
def _image_size_cached(path: str, _mtime_ns: int, _size: int) -> tuple[int, int]:
    size = _header_size(path)
    return size if size is not None else _decoded_size(path)


def _header_size(path: str) -> tuple[int, int] | None:
    """``(w, h)`` from the header of a PNG, JPEG, BMP or GIF; None for another format or a bad header.

    Pillow's image class for the format is built directly rather than through ``Image.open``: it
    reads the same header, but ``Image.open`` also refuses or warns about images of more than about
    89 million pixels, a limit that protects a decoder and does not concern reading a size.
    """
    from PIL import BmpImagePlugin, GifImagePlugin, JpegImagePlugin, PngImagePlugin

    readers = (
        (_PNG_SIGNATURE, PngImagePlugin.PngImageFile),
        (b"\xff\xd8", JpegImagePlugin.JpegImageFile),
        (b"BM", BmpImagePlugin.BmpImageFile),
        (b"GIF8", GifImagePlugin.GifImageFile),
    )
    try:
        with open(path, "rb") as fh, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # Pillow warns about damaged metadata; only the size is read
            head = fh.read(8)
            reader = next((cls for sig, cls in readers if head.startswith(sig)), None)
            if reader is None:
                return None
            fh.seek(0)
            im = reader(fh)
            w, h = im.size
            if reader is JpegImagePlugin.JpegImageFile and _exif_orientation(im.info.get("exif")) in (5, 6, 7, 8):
                return h, w
            return w, h
    except (OSError, SyntaxError, ValueError, EOFError, struct.error):
        return None


def _exif_orientation(exif: bytes | None) -> int:
    """The orientation tag (0x0112) of a JPEG's EXIF block; 1 when there is none or it cannot be read.

    ``Image.Exif.load`` of the block itself, not ``Image.getexif()``: that also takes an orientation
    from XMP metadata, which OpenCV does not apply.
    """
    if not exif:
        return 1
    from PIL import Image

    tags = Image.Exif()
    try:
        tags.load(exif)
        value = tags.get(0x0112, 1)
    except (OSError, SyntaxError, ValueError, EOFError, KeyError, TypeError, struct.error):
        return 1
    if isinstance(value, tuple) and value:
        value = value[0]
    return value if isinstance(value, int) else 1


def check_image_complete(path: str | os.PathLike) -> None:
    """Refuse an image file that was cut short (an interrupted copy or download).

    A JPEG must hold its end-of-image marker (``FF D9``) after the start of its image data, a PNG
    its ``IEND`` chunk. OpenCV's ``imread`` decodes a truncated JPEG without an error (the missing
    rows come out grey), so a decoder cannot be relied on to notice. Data appended after the end
    marker (motion photos) is accepted. Other formats are left to the decoder. Reads the headers
    and the last 1 KiB; the whole file only when the marker is not there.

    Raises:
        DataError: ``"<file>: truncated JPEG (no end-of-image marker)"`` (or PNG), or the file
            cannot be read.
    """
    p = os.fspath(path)
    try:
        with open(p, "rb") as fh:
            head = fh.read(8)
            size = fh.seek(0, os.SEEK_END)
            if head[:2] == b"\xff\xd8":
                complete, kind = _jpeg_complete(fh, size), "JPEG (no end-of-image marker)"
            elif head == _PNG_SIGNATURE:
                complete, kind = _has_after(fh, 8, size, b"IEND"), "PNG (no IEND chunk)"
            else:
                return
    except OSError as exc:
        raise DataError(f"{p}: cannot read image ({exc.strerror or exc})") from None
    except (struct.error, ValueError):
        complete, kind = False, "JPEG (damaged header)"
    if not complete:
        raise DataError(f"{p}: truncated {kind}")


def _has_after(fh, start: int, size: int, marker: bytes) -> bool:
    """Whether ``marker`` occurs in the file at or after ``start`` (the last 1 KiB first)."""
    tail = max(start, size - _TAIL_BYTES)
    fh.seek(tail)
    if marker in fh.read():
        return True
    if tail == start:
        return False
    fh.seek(start)
    return marker in fh.read()


def _jpeg_complete(fh, size: int) -> bool:
    """Whether a JPEG's end-of-image marker follows the start of its first scan (its image data)."""
    for marker in _jpeg_markers(fh):
        if marker == 0xD9:  # an end marker before any image data
            return False
        raw = fh.read(2)
        if len(raw) < 2:
            return False
        seg_len = struct.unpack(">H", raw)[0]
        if marker == 0xDA:  # start of scan: entropy-coded data follows its header
            return _has_after(fh, fh.tell() + seg_len - 2, size, b"\xff\xd9")
        fh.seek(seg_len - 2, os.SEEK_CUR)
    return False


def _jpeg_markers(fh) -> Iterator[int]:
    """The JPEG's segment markers from the start of the file, standalone markers skipped.

    After each yielded marker the file is positioned at its two length bytes (at whatever follows an
    end-of-image ``0xD9``); the caller reads or skips the segment before asking for the next marker.
    Ends at the end of the file.
    """
    fh.seek(2)
    while True:
        byte = fh.read(1)
        while byte and byte != b"\xff":
            byte = fh.read(1)
        while byte == b"\xff":
            byte = fh.read(1)
        if not byte:
            return
        marker = byte[0]
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
            continue
        yield marker


def _decoded_size(path: str) -> tuple[int, int]:
    import cv2

    try:
        im = cv2.imread(path, cv2.IMREAD_COLOR)  # applies EXIF orientation, like the loaders do
    except cv2.error:  # OpenCV refuses some headers (wider than its limit) by raising
        im = None
    if im is None:
        check_image_complete(path)  # a file cut short inside its header is named as truncated
        raise DataError(f"{path}: not a readable image")
    return int(im.shape[1]), int(im.shape[0])
