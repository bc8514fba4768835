"""Box labels from a segmentation mask, and the YOLO text format (box formats: :mod:`wtkit.detect.boxes`).

Pixel convention: pixel ``(x, y)`` covers ``[x, x + 1) × [y, y + 1)`` in image coordinates
(origin top-left, x to the right, y down). A box ``(x1, y1, x2, y2)`` is half-open, so an object
covering columns 10..19 has ``x1 = 10, x2 = 20`` and width 10. Visible boxes are computed from the
pixels of the segmentation mask, so they are clipped to the image by construction.

Everything here is pure (numpy in, numbers out) and unit-tested against hand-computed values.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from wtkit.detect.boxes import box_to_yolo

Box = tuple[int, int, int, int]
"""An integer pixel box ``(x1, y1, x2, y2)``, half-open (``x2``/``y2`` exclusive)."""


@dataclass(frozen=True)
class PartStats:
    """Pixels of every part id in a segmentation mask.

    Attributes:
        ids: part ids present in the mask, ascending, shape (K,).
        count: visible pixel count per id, shape (K,).
        rows: per id, whether each image row holds a pixel of it, shape (K, H) bool.
        cols: per id, whether each image column holds a pixel of it, shape (K, W) bool.
    """

    ids: np.ndarray
    count: np.ndarray
    rows: np.ndarray
    cols: np.ndarray


def part_stats(seg: np.ndarray) -> PartStats:
    """Count pixels and row/column occupancy of every part id in ``seg`` in one pass.

    Args:
        seg: integer mask, shape (H, W); values >= 0 are part ids, negative values are nothing.

    Returns:
        The :class:`PartStats` of the ids present. Cost is independent of the number of objects
        (three ``bincount`` passes over the labelled pixels).
    """
    if seg.ndim != 2:
        raise ValueError(f"seg must be a 2-D mask, got shape {seg.shape}")
    h, w = seg.shape
    flat = seg.ravel()
    pix = np.flatnonzero(flat >= 0)
    if pix.size == 0:
        empty = np.zeros(0, np.int64)
        return PartStats(empty, empty, np.zeros((0, h), bool), np.zeros((0, w), bool))
    values = flat[pix].astype(np.int64)
    ids, inverse = np.unique(values, return_inverse=True) if values.max() > 4 * 65536 else _dense_unique(values)
    k = ids.size
    count = np.bincount(inverse, minlength=k)
    rows = np.bincount(inverse * h + pix // w, minlength=k * h).reshape(k, h) > 0
    cols = np.bincount(inverse * w + pix % w, minlength=k * w).reshape(k, w) > 0
    return PartStats(ids, count, rows, cols)


def _dense_unique(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(values, return_inverse=True)`` for small non-negative ints, without sorting."""
    present = np.bincount(values) > 0
    ids = np.flatnonzero(present)
    lookup = np.cumsum(present) - 1
    return ids, lookup[values]


def visible_box(stats: PartStats, part_ids: Iterable[int]) -> tuple[Box | None, int]:
    """Extent and pixel count of the union of ``part_ids`` in the mask.

    Equivalent to the extent of ``np.isin(seg, part_ids)``.

    Returns:
        ``(box, pixels)``: the half-open pixel box (``None`` when no pixel is visible) and the
        number of visible pixels.
    """
    ids = stats.ids
    if ids.size == 0:
        return None, 0
    wanted = np.asarray(list(part_ids), np.int64)
    pos = np.minimum(np.searchsorted(ids, wanted), ids.size - 1)  # ids are sorted: no np.isin needed
    sel = np.unique(pos[ids[pos] == wanted])
    if sel.size == 0:
        return None, 0
    pixels = int(stats.count[sel].sum())
    if sel.size == 1:
        rows, cols = np.flatnonzero(stats.rows[sel[0]]), np.flatnonzero(stats.cols[sel[0]])
    else:
        rows = np.flatnonzero(stats.rows[sel].any(axis=0))
        cols = np.flatnonzero(stats.cols[sel].any(axis=0))
    return (int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1), pixels


def visibility(visible_px: int, amodal_px: int) -> float:
    """Fraction of the object's full silhouette that is visible (0..1; 0 when it has no silhouette)."""
    if amodal_px <= 0:
        return 0.0
    return min(1.0, visible_px / amodal_px)


def truncation(amodal_px_in_frame: int, amodal_px: int) -> float:
    """Fraction of the object's full silhouette outside the image (0..1; 1 when it has no silhouette)."""
    if amodal_px <= 0:
        return 1.0
    return min(1.0, max(0.0, 1.0 - amodal_px_in_frame / amodal_px))


def keep_box(
    box: Box | None, pixels: int, vis: float, min_pixels: int, min_box_side: int, min_visibility: float
) -> bool:
    """Whether an instance becomes a label: enough visible pixels, a wide/tall enough box, visible enough."""
    if box is None or pixels < max(1, min_pixels):
        return False
    x1, y1, x2, y2 = box
    return min(x2 - x1, y2 - y1) >= min_box_side and vis >= min_visibility


def yolo_line(class_id: int, box: Sequence[float], width: int, height: int) -> str:
    """One YOLO label line ``class cx cy w h`` with 6 decimals (no newline); the box conversion is
    :func:`wtkit.detect.boxes.box_to_yolo`."""
    cx, cy, w, h = box_to_yolo(box, width, height)
    return f"{class_id} {cx:.6f} {cy:.6f} {w:.6f} {h:.6f}"


def parse_yolo_line(line: str) -> tuple[int, tuple[float, float, float, float]]:
    """Inverse of :func:`yolo_line`: ``(class_id, (cx, cy, w, h))``."""
    fields = line.split()
    if len(fields) != 5:
        raise ValueError(f"expected 5 values 'class cx cy w h', got {line!r}")
    cx, cy, w, h = (float(v) for v in fields[1:])
    return int(fields[0]), (cx, cy, w, h)
