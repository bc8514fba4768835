"""Principal axes of blade components: which blades a point lies beside the middle of.

A blade has its hub beyond one of its ends, on its axis; a point whose projection on the axis
falls well inside a long straight blade (a nacelle or tower that the blade crosses in front of)
is not that blade's hub. Hub search (:mod:`wtkit.data.masks.hubs`) and blade assignment
(:mod:`wtkit.data.masks.blades`) both use this rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def straight(t: np.ndarray, p: np.ndarray, width: float) -> bool:
    """Whether pixels (``t`` along, ``p`` across an axis) form one straight strip: the middle
    third's centre line lies on the line through the outer thirds' centre lines."""
    lo, hi = float(t.min()), float(t.max())
    edges = lo + (hi - lo) * np.array([1 / 3, 2 / 3])
    parts = [p[t < edges[0]], p[(t >= edges[0]) & (t < edges[1])], p[t >= edges[1]]]
    if any(part.size == 0 for part in parts):
        return True
    m0, m1, m2 = (float(np.median(part)) for part in parts)
    return abs(m1 - (m0 + m2) / 2) < 0.25 * width


@dataclass(frozen=True)
class BladeAxes:
    """Principal axis of every blade component that is one long straight blade.

    Components that are not long and thin (several blades joined at their hub) or that bend (two
    blades joined in a V) have no axis and never rule a point out.

    Attributes:
        comp: component label per pixel of the pixel list it was built from.
        params: per component with an axis, ``(cx, cy, ux, uy, lo, hi, width)``: the centroid,
            the unit axis, the extent along it (relative to the centroid) and the strip's width.
    """

    comp: np.ndarray
    params: dict[int, tuple[float, float, float, float, float, float, float]]

    @classmethod
    def build(cls, comp: np.ndarray, xs: np.ndarray, ys: np.ndarray, min_pixels: int = 50) -> BladeAxes:
        """Axes of the components ``comp`` (one label per pixel ``(xs, ys)``) of at least ``min_pixels``."""
        params = {}
        order = np.argsort(comp, kind="stable")
        bounds = np.flatnonzero(np.diff(comp[order])) + 1
        for idx in np.split(order, bounds):
            if idx.size < min_pixels:
                continue
            px, py = xs[idx] + 0.5, ys[idx] + 0.5
            cx, cy = float(px.mean()), float(py.mean())
            evals, evecs = np.linalg.eigh(np.cov(np.stack([px - cx, py - cy])))
            if evals[0] <= 0 or evals[1] < 16 * evals[0]:  # not one long blade (length < 4x width)
                continue
            ux, uy = (float(v) for v in evecs[:, 1])
            t = (px - cx) * ux + (py - cy) * uy
            width = math.sqrt(12.0 * float(evals[0]))  # a strip of width w has variance w^2 / 12 across
            if not straight(t, -(px - cx) * uy + (py - cy) * ux, width):
                continue  # bent: two blades joined at their hub (a V), not one blade
            params[int(comp[idx[0]])] = (cx, cy, ux, uy, float(t.min()), float(t.max()), width)
        return cls(comp, params)

    def crossed(self, x: float, y: float) -> set[int]:
        """The components that pass beside the point ``(x, y)``: it projects into their middle
        70 % along the axis and lies off the axis by at least 0.4 of their width (a point on the
        axis is where two collinear blades, up and down in a side view, meet at their hub)."""
        out = set()
        for c, (cx, cy, ux, uy, lo, hi, width) in self.params.items():
            th = (x - cx) * ux + (y - cy) * uy
            off = abs(-(x - cx) * uy + (y - cy) * ux)
            if lo + 0.15 * (hi - lo) < th < hi - 0.15 * (hi - lo) and off >= 0.4 * width:
                out.add(c)
        return out
