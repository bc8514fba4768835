"""Small figures of detections on photographs: ground truth beside predictions, and single boxes
(a false positive, a miss) highlighted in their image.

Draws what it is given (images, boxes as ``(class, x1, y1, x2, y2)`` pixels of the original
image, predictions with a score); choosing which boxes to show is the caller's business
(``wtkit eval --error-figures`` chooses with :mod:`wtkit.eval.errors`). Sheets are written as
palette PNGs (128 colours by default), a few tens of KB per photograph at 320 px.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from wtkit.fsio import atomic_write_bytes
from wtkit.viz.preview import LabelledBox, class_colour, draw_labels, mosaic

ScoredBox = tuple[int, float, float, float, float, float]
"""``(class_id, x1, y1, x2, y2, score)`` in pixels of the original image."""

HIGHLIGHT_BGR = (0, 255, 255)  # yellow: no class has it


def _resized(image_bgr: np.ndarray, width: int) -> tuple[np.ndarray, float]:
    scale = width / image_bgr.shape[1]
    size = (width, max(1, round(image_bgr.shape[0] * scale)))
    interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
    return cv2.resize(image_bgr, size, interpolation=interp), scale


def caption(tile: np.ndarray, text: str) -> np.ndarray:
    """``tile`` with a 16 px black strip on top carrying ``text`` in white."""
    strip = np.zeros((16, tile.shape[1], 3), np.uint8)
    cv2.putText(strip, text, (3, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (255, 255, 255), 1, cv2.LINE_AA)
    return np.concatenate([strip, tile], axis=0)


def draw_predictions(
    image_bgr: np.ndarray, preds: Sequence[ScoredBox], names: Sequence[str], scale: float = 1.0, conf: float = 0.25
) -> np.ndarray:
    """A copy of ``image_bgr`` with the predictions scoring at least ``conf`` drawn in class colours."""
    shown = [p for p in preds if p[5] >= conf]
    out = draw_labels(image_bgr, [(int(c), x1, y1, x2, y2) for c, x1, y1, x2, y2, _ in shown], names, scale)
    for c, x1, _y1, _x2, y2, score in shown:
        p = (int(round(x1 * scale)) + 2, min(out.shape[0] - 3, int(round(y2 * scale)) - 3))
        cv2.putText(out, f"{score:.2f}", p, cv2.FONT_HERSHEY_SIMPLEX, 0.33, class_colour(int(c)), 1, cv2.LINE_AA)
    return out


def comparison_tile(
    image_bgr: np.ndarray,
    gt: Sequence[LabelledBox],
    preds: Sequence[ScoredBox],
    names: Sequence[str],
    width: int = 320,
    conf: float = 0.25,
    title: str = "",
) -> np.ndarray:
    """Ground truth (left) beside the predictions at ``conf`` or more (right), each ``width`` px wide."""
    small, scale = _resized(image_bgr, width)
    left = caption(draw_labels(small, gt, names, scale), f"{title}  ground truth".strip())
    right = caption(draw_predictions(small, preds, names, scale, conf), f"predictions (conf >= {conf:g})")
    gap = np.zeros((left.shape[0], 2, 3), np.uint8)
    return np.concatenate([left, gap, right], axis=1)


def highlight_tile(
    image_bgr: np.ndarray,
    box: Sequence[float],
    context: Sequence[LabelledBox],
    names: Sequence[str],
    width: int = 320,
    text: str = "",
) -> np.ndarray:
    """The image ``width`` px wide with ``context`` boxes in class colours and ``box``
    (``x1, y1, x2, y2``: the false positive or the miss) thick in yellow, captioned ``text``."""
    small, scale = _resized(image_bgr, width)
    out = draw_labels(small, context, names, scale)
    x1, y1, x2, y2 = (int(round(v * scale)) for v in box)
    cv2.rectangle(out, (x1, y1), (max(x1, x2 - 1), max(y1, y2 - 1)), HIGHLIGHT_BGR, 2, cv2.LINE_8)
    return caption(out, text)


def sheet(tiles: Sequence[np.ndarray], cols: int) -> np.ndarray:
    """Tiles of one size on a grid (padded to the tallest tile)."""
    h = max(t.shape[0] for t in tiles)
    w = max(t.shape[1] for t in tiles)
    padded = []
    for t in tiles:
        canvas = np.zeros((h, w, 3), np.uint8)
        canvas[: t.shape[0], : t.shape[1]] = t
        padded.append(canvas)
    return mosaic(padded, cols=cols)


def comparison_sheet(
    items: Sequence[tuple[np.ndarray, Sequence[LabelledBox], Sequence[ScoredBox], str]],
    names: Sequence[str],
    width: int = 320,
    conf: float = 0.25,
) -> np.ndarray:
    """One :func:`comparison_tile` per ``(image_bgr, ground truth, predictions, title)``, in one column."""
    tiles = [comparison_tile(img, gt, preds, names, width, conf, title) for img, gt, preds, title in items]
    return sheet(tiles, cols=1)


def highlight_sheet(
    items: Sequence[tuple[np.ndarray, Sequence[float], Sequence[LabelledBox], str]],
    names: Sequence[str],
    width: int = 320,
    cols: int = 2,
) -> np.ndarray:
    """One :func:`highlight_tile` per ``(image_bgr, box, context boxes, text)``, ``cols`` per row."""
    tiles = [highlight_tile(img, box, context, names, width, text) for img, box, context, text in items]
    return sheet(tiles, cols=cols)


def write_small_png(path: str | Path, image_bgr: np.ndarray, colors: int = 128) -> Path:
    """Write ``image_bgr`` as a palette PNG with at most ``colors`` colours (atomically)."""
    from PIL import Image

    rgb = Image.fromarray(np.ascontiguousarray(image_bgr[:, :, ::-1]))
    pal = rgb.quantize(colors=colors, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    buf = io.BytesIO()
    pal.save(buf, format="PNG", optimize=True)
    return atomic_write_bytes(path, buf.getvalue())
