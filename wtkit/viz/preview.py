"""A mosaic of generated images with their labels drawn, for a person to check a dataset at a glance."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from wtkit.errors import DataError
from wtkit.fsio import atomic_write_bytes

CLASS_COLOURS_BGR: tuple[tuple[int, int, int], ...] = (
    (0, 140, 255),  # rotor: orange
    (255, 220, 0),  # blade: cyan
    (220, 0, 220),  # tower: magenta
    (0, 220, 0),
    (0, 0, 255),
    (255, 0, 0),
)

LabelledBox = tuple[int, float, float, float, float]
"""``(class_id, x1, y1, x2, y2)`` in pixels of the original image."""


def class_colour(class_id: int) -> tuple[int, int, int]:
    """BGR colour of a class (cycled after the palette's end)."""
    return CLASS_COLOURS_BGR[class_id % len(CLASS_COLOURS_BGR)]


def draw_labels(
    image_bgr: np.ndarray, boxes: Sequence[LabelledBox], names: Sequence[str], scale: float = 1.0
) -> np.ndarray:
    """A copy of ``image_bgr`` (H, W, 3 uint8) with each box drawn, and its class name above boxes wide enough.

    Args:
        image_bgr: the (possibly resized) image to draw on.
        boxes: boxes in pixels of the original image.
        names: class names by index.
        scale: factor from original-image pixels to ``image_bgr`` pixels.
    """
    out = image_bgr.copy()
    font, font_scale = cv2.FONT_HERSHEY_SIMPLEX, 0.35
    for class_id, x1, y1, x2, y2 in boxes:
        colour = class_colour(class_id)
        p1 = (int(round(x1 * scale)), int(round(y1 * scale)))
        p2 = (max(p1[0], int(round(x2 * scale)) - 1), max(p1[1], int(round(y2 * scale)) - 1))
        cv2.rectangle(out, p1, p2, colour, 1, cv2.LINE_8)
        text = names[class_id] if class_id < len(names) else str(class_id)
        (tw, th), base = cv2.getTextSize(text, font, font_scale, 1)
        if p2[0] - p1[0] + 1 < tw:  # no tag on boxes narrower than their name: the legend gives the colour
            continue
        ty = p1[1] - 2 if p1[1] - th - base - 2 >= 0 else p1[1] + th + 2
        cv2.rectangle(out, (p1[0], ty - th - 1), (p1[0] + tw + 1, ty + base - 1), colour, -1)
        cv2.putText(out, text, (p1[0] + 1, ty - 1), font, font_scale, (0, 0, 0), 1, cv2.LINE_AA)
    return out


def mosaic(tiles: Sequence[np.ndarray], cols: int = 4, gap: int = 2) -> np.ndarray:
    """Tiles of equal shape (h, w, 3) on a grid ``cols`` wide with ``gap`` px of black between them."""
    if not tiles:
        raise ValueError("mosaic needs at least one tile")
    h, w = tiles[0].shape[:2]
    cols = min(cols, len(tiles))
    rows = math.ceil(len(tiles) / cols)
    canvas = np.zeros((rows * h + (rows - 1) * gap, cols * w + (cols - 1) * gap, 3), np.uint8)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, cols)
        canvas[r * (h + gap) : r * (h + gap) + h, c * (w + gap) : c * (w + gap) + w] = tile
    return canvas


def legend(width: int, names: Sequence[str], height: int = 18) -> np.ndarray:
    """A strip ``height`` px tall listing each class name in its colour."""
    strip = np.zeros((height, width, 3), np.uint8)
    x = 4
    for class_id, name in enumerate(names):
        cv2.rectangle(strip, (x, 4), (x + 10, height - 5), class_colour(class_id), -1)
        cv2.putText(strip, name, (x + 14, height - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
        x += 24 + 8 * len(name)
    return strip


def write_preview(
    path: str | Path,
    items: Sequence[tuple[Path, Sequence[LabelledBox]]],
    names: Sequence[str],
    tile_width: int = 320,
    cols: int = 4,
    jpeg_quality: int = 90,
) -> Path:
    """Write a JPEG mosaic of ``items`` (image file, its boxes) with labels drawn, atomically.

    Every image is resized to ``tile_width`` px wide (keeping the aspect of the first image);
    a legend of class colours is added at the bottom.
    """
    tiles = []
    tile_size: tuple[int, int] | None = None
    for image_path, boxes in items:
        img = cv2.imread(str(image_path), cv2.IMREAD_COLOR)
        if img is None:
            raise DataError(f"{image_path}: not a readable image")
        if tile_size is None:
            tile_size = (tile_width, max(1, round(img.shape[0] * tile_width / img.shape[1])))
        scale = tile_size[0] / img.shape[1]
        interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
        tiles.append(draw_labels(cv2.resize(img, tile_size, interpolation=interp), boxes, names, scale))
    grid = mosaic(tiles, cols=cols)
    canvas = np.concatenate([grid, legend(grid.shape[1], names)], axis=0)
    ok, buf = cv2.imencode(".jpg", canvas, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
    if not ok:
        raise RuntimeError("JPEG encoding of the preview failed")
    return atomic_write_bytes(path, buf.tobytes())
