"""Rays from a point through a mask: polar sampling, how far each ray stays inside the mask, and
the angular width of the mask along circles around the point.

Angles are in image coordinates (0 = +x, pi / 2 = +y, i.e. down), radii in pixels; a pixel
``(x, y)`` is the square ``[x, x + 1) x [y, y + 1)`` with its centre at ``(x + 0.5, y + 0.5)``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import cv2
import numpy as np

if TYPE_CHECKING:
    from wtkit.data.masks.hubs import Hub


def angles(xs: np.ndarray, ys: np.ndarray, hub: Hub) -> tuple[np.ndarray, np.ndarray]:
    """Distance (px) and angle (radians, 0..2 pi) of the pixel centres ``(xs, ys)`` from the hub."""
    dx, dy = xs + 0.5 - hub.x, ys + 0.5 - hub.y
    return np.hypot(dx, dy), np.mod(np.arctan2(dy, dx), 2 * math.pi)


def polar_samples(image: np.ndarray, x: float, y: float, n_ang: int, n_r: int) -> np.ndarray:
    """``image`` sampled on rays from ``(x, y)``: (n_ang, n_r) bool, False outside the image.

    Ray ``i`` has the angle ``(i + 0.5) * 2 pi / n_ang``; sample ``j`` lies ``j`` px from the
    origin, in pixel ``(floor(x'), floor(y'))``.
    """
    ang = (np.arange(n_ang, dtype=np.float32) + 0.5) * np.float32(2 * math.pi / n_ang)
    r = np.arange(n_r, dtype=np.float32)
    # pixel centres are at integer + 0.5 for remap's nearest neighbour: shift by -0.5 to floor
    map_x = np.float32(x - 0.5) + np.cos(ang)[:, None] * r[None, :]
    map_y = np.float32(y - 0.5) + np.sin(ang)[:, None] * r[None, :]
    src = image.view(np.uint8) if image.dtype == bool else image
    out = cv2.remap(src, map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return out > 0


def reach(
    filled: np.ndarray, x: float, y: float, start_r: float, radius: float, gap: int, n_ang: int | None = None
) -> tuple[np.ndarray, int]:
    """Per angle bin, how far a ray from ``(x, y)`` stays inside ``filled``.

    Gaps of at most ``gap`` px are crossed, and the first ``start_r`` px count as inside (the
    hub). Returns ``(reach [n_ang] in px, n_ang)``; bin ``i`` covers angles
    ``[i, i + 1) * 2 pi / n_ang`` (see :func:`polar_samples`). ``n_ang`` defaults to rays about
    3 px apart at ``radius`` (360 to 1024).
    """
    if n_ang is None:
        n_ang = _n_angles(radius)
    n_r = int(math.ceil(radius)) + 2
    samples = polar_samples(filled, x, y, n_ang, n_r)
    samples[:, : int(math.ceil(start_r)) + 1] = True
    g = gap + 1
    empty = (~samples).view(np.uint8)
    # full_gap[:, k]: samples k .. k + g - 1 are all empty (erosion along the ray, anchored at k)
    full_gap = cv2.erode(empty, np.ones((1, g), np.uint8), anchor=(0, 0), borderType=cv2.BORDER_CONSTANT, borderValue=1)
    first = np.where(full_gap.any(axis=1), full_gap.argmax(axis=1), n_r)
    return first.astype(np.int64), n_ang


def _n_angles(radius: float) -> int:
    return int(np.clip(math.ceil(2 * math.pi * radius / 3.0), 360, 1024))


def arc_runs(polar: np.ndarray, empty_row: int) -> np.ndarray:
    """Per polar cell, the length (in angle bins) of the run of True cells along the angle axis
    that contains it (0 for False cells).

    Runs are counted circularly from ``empty_row``, a ray that leaves the mask early (its cells
    are nearly all False), so that no run is cut at the seam of the angle axis.
    """
    n = polar.shape[0]
    rolled = np.roll(polar, -empty_row, axis=0)
    idx = np.arange(n, dtype=np.int32)[:, None]
    start = np.maximum.accumulate(np.where(rolled, np.int32(-1), idx), axis=0) + 1
    end = np.flip(np.minimum.accumulate(np.flip(np.where(rolled, np.int32(n), idx), 0), axis=0), 0)
    return np.roll(np.where(rolled, end - start, 0).astype(np.int32), empty_row, axis=0)
