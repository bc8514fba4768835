"""Orphan blades: blade pixels no hub claims (the hub is out of the frame, hidden, or not
painted). Each is one blade and one rotor; collinear pieces of one blade cut by a tower in front
of it are joined first."""

from __future__ import annotations

import math

import numpy as np

from wtkit.data.masks.config import SeparationConfig
from wtkit.data.masks.pixels import components, segment_fill

_ALIGNED_DEG = 10.0
"""Two pieces are in line when their axes and the line between their centroids agree this closely."""


def orphan_groups(orphan: np.ndarray, filled: np.ndarray, cfg: SeparationConfig) -> list[tuple[np.ndarray, np.ndarray]]:
    """Pixel sets ``(ys, xs)`` of orphan blades; collinear pieces (a blade cut by a tower) are joined.

    Two components are joined when their principal axes and the segment between their centroids
    agree within 10 degrees and at least 90 % of that segment lies inside ``filled``.
    """
    _, comps = components(orphan, cfg.min_pixels)
    pieces = []
    for _k, ys, xs in comps:
        pieces.append([ys, xs, *_axis(ys, xs)])
    parent = list(range(len(pieces)))

    def find(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    def close(u: float, v: float) -> bool:  # two directions (mod pi) within 10 degrees
        d = abs(u - v) % math.pi
        return min(d, math.pi - d) < math.radians(_ALIGNED_DEG)

    for i in range(len(pieces)):
        for j in range(i + 1, len(pieces)):
            _, _, xi, yi, ai = pieces[i]
            _, _, xj, yj, aj = pieces[j]
            link = math.atan2(yj - yi, xj - xi) % math.pi
            aligned = close(ai, aj) and close(ai, link) and close(aj, link)
            if aligned and segment_fill(filled, (xi, yi), (xj, yj)) >= 0.9:
                parent[find(j)] = find(i)
    groups: dict[int, list[int]] = {}
    for i in range(len(pieces)):
        groups.setdefault(find(i), []).append(i)
    return [
        (np.concatenate([pieces[i][0] for i in g]), np.concatenate([pieces[i][1] for i in g])) for g in groups.values()
    ]


def _axis(ys: np.ndarray, xs: np.ndarray) -> tuple[float, float, float]:
    """Centroid and principal direction (radians, 0..pi) of a pixel set."""
    cx, cy = float(xs.mean()) + 0.5, float(ys.mean()) + 0.5
    if ys.size < 3:
        return cx, cy, 0.0
    cov = np.cov(np.stack([xs.astype(np.float64), ys.astype(np.float64)]))
    evals, evecs = np.linalg.eigh(cov)
    vx, vy = evecs[:, int(np.argmax(evals))]
    return cx, cy, math.atan2(vy, vx) % math.pi
