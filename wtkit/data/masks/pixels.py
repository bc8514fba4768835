"""Pixel-set primitives: the box of a pixel set, connected components, horizontal runs, and how
much of a straight segment lies inside a mask.

Boxes are half-open integer pixel boxes ``(x1, y1, x2, y2)`` (:data:`wtkit.data.labels.Box`).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from wtkit.data.labels import Box


def box_of(ys: np.ndarray, xs: np.ndarray) -> Box:
    """The half-open box of the pixels ``(ys, xs)``."""
    return int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1


def union(a: Box, b: Box) -> Box:
    """The smallest box holding both boxes."""
    return min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])


def components(binary: np.ndarray, min_pixels: int) -> tuple[np.ndarray, list[tuple[int, np.ndarray, np.ndarray]]]:
    """8-connected components of at least ``min_pixels``: the label image and ``(label, ys, xs)``."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(binary.astype(np.uint8), connectivity=8)
    out = []
    for k in range(1, n):
        if stats[k, cv2.CC_STAT_AREA] < max(1, min_pixels):
            continue
        x, y, w, h = (int(v) for v in stats[k, :4])
        ys, xs = np.nonzero(labels[y : y + h, x : x + w] == k)
        out.append((k, ys + y, xs + x))
    return labels, out


def runs(crop: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Horizontal runs of a boolean crop: ``(row, x0, x1)`` (x1 exclusive), row-major order."""
    padded = np.zeros((crop.shape[0], crop.shape[1] + 2), np.int8)
    padded[:, 1:-1] = crop
    d = np.diff(padded, axis=1)
    rs, x0 = np.nonzero(d == 1)
    re, x1 = np.nonzero(d == -1)
    assert (rs == re).all()
    return rs, x0, x1


def segment_fill(filled: np.ndarray, p: tuple[float, float], q: tuple[float, float]) -> float:
    """Fraction of the samples (1 px apart) on the segment p-q that are inside ``filled``."""
    n = max(2, int(math.hypot(q[0] - p[0], q[1] - p[1])) + 1)
    xs = np.clip(np.round(np.linspace(p[0], q[0], n)).astype(int), 0, filled.shape[1] - 1)
    ys = np.clip(np.round(np.linspace(p[1], q[1], n)).astype(int), 0, filled.shape[0] - 1)
    return float(filled[ys, xs].mean())
