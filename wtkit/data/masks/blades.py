"""Blades to hubs: which hub's rotor every blade pixel belongs to.

A hub claims a blade pixel when the straight ray from the hub to it stays inside the
blade-or-tower mask (seams of up to ``ray_gap`` px crossed), since blades radiate from their
hub. Of several hubs, the one whose circle through the pixel has the shortest arc inside the
blade wins (a blade's own hub sees it square to its length); a hub never claims a long straight
blade it sits beside the middle of (:class:`~wtkit.data.masks.axes.BladeAxes`); tower-top hubs
only take what no head claims; a hub that wins less than its own area is dropped. Pixels of a
component mostly claimed take the hub of the nearest claimed pixel; the other components are
orphans (:mod:`wtkit.data.masks.orphans`).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from wtkit.data.masks.axes import BladeAxes
from wtkit.data.masks.config import SeparationConfig
from wtkit.data.masks.hubs import Hub
from wtkit.data.masks.pixels import components
from wtkit.data.masks.rays import angles, arc_runs, polar_samples, reach

_TOWER_TOP_PENALTY = 1e6
"""Added to a tower-top hub's arcs: a head (nacelle or hub painted) is surer than a tower top."""


def assign_blades(blade: np.ndarray, filled: np.ndarray, hubs: list[Hub], cfg: SeparationConfig) -> np.ndarray:
    """Hub index per blade pixel: int32 (H, W), -1 where no hub claims the pixel or off the blades.

    A hub claims a blade pixel when its ray to the pixel stays inside the mask. Of several hubs,
    the one whose circle through the pixel has the shortest arc inside the blade wins: the
    circle around a blade's own hub crosses the blade square to its length (the arc is the
    chord), a circle around any other point crosses it obliquely (a longer arc). Pixels seen
    under an angle wider than ``fan_deg`` are not claimed (except near the hub, where blade roots
    are wide). A hub on a tower top (no head painted) only claims pixels that no head claims.

    Args:
        blade: bool (H, W), the blade pixels.
        filled: bool (H, W), blade or tower pixels with painting seams closed.
        hubs: the hubs found.
        cfg: thresholds.
    """
    owner = np.full(blade.shape, -1, np.int32)
    ys, xs = np.nonzero(blade)
    if not hubs or ys.size == 0:
        return owner
    arc = np.full((len(hubs), ys.size), np.inf)
    for k, hub in enumerate(hubs):
        _arc_lengths(arc[k], hub, blade, filled, ys, xs, cfg)
    labels, _ = components(blade, 1)
    flat_lab = labels[ys, xs]
    axes = BladeAxes.build(flat_lab, xs, ys)
    for k, hub in enumerate(hubs):  # a hub beside the middle of a blade is not its hub
        for c in axes.crossed(hub.x, hub.y):
            arc[k, axes.comp == c] = np.inf
    choice, claimed = _drop_weak_hubs(arc, hubs, cfg)
    owner[ys[claimed], xs[claimed]] = choice[claimed]
    _whole_components(owner, blade, labels, flat_lab, claimed, cfg)
    return owner


def _arc_lengths(
    out: np.ndarray,
    hub: Hub,
    blade: np.ndarray,
    filled: np.ndarray,
    ys: np.ndarray,
    xs: np.ndarray,
    cfg: SeparationConfig,
) -> None:
    """Write into ``out`` (one entry per blade pixel ``(ys, xs)``, inf where the hub does not claim
    it) the length of the arc of the hub's circle through the pixel that lies inside the blade.

    Tower-top hubs get :data:`_TOWER_TOP_PENALTY` added; a tower-top hub whose blades do not
    radiate from it (:func:`_radiates`) claims nothing.
    """
    fan = math.radians(cfg.fan_deg)
    r, theta = angles(xs, ys, hub)
    radius = float(r.max()) + 2
    gap = cfg.ray_gap + int(round(0.1 * hub.radius))
    dist, n_ang = reach(filled, hub.x, hub.y, 2.0, radius, gap)
    polar = polar_samples(blade, hub.x, hub.y, n_ang, int(math.ceil(radius)) + 2)
    polar &= np.arange(polar.shape[1])[None, :] < dist[:, None]
    runs = arc_runs(polar, int(np.argmin(dist)))
    a = np.minimum((theta * n_ang / (2 * math.pi)).astype(np.int64), n_ang - 1)
    ri = np.minimum(r.astype(np.int64), polar.shape[1] - 1)
    width = np.maximum(np.maximum(runs[a, ri], runs[(a + 1) % n_ang, ri]), runs[(a - 1) % n_ang, ri])
    best_reach = np.maximum(np.maximum(dist[a], dist[(a + 1) % n_ang]), dist[(a - 1) % n_ang])
    ang = np.maximum(width, 1) * (2 * math.pi / n_ang)
    reached = r <= best_reach
    if hub.source == "tower-top" and not _radiates(ang[reached], r[reached], hub.radius, fan):
        return  # a tower whose top is hidden by a blade crossing in front: no hub there
    ok = reached & ((ang <= fan) | (r <= 3 * hub.radius + 3))
    out[ok] = ang[ok] * np.maximum(r[ok], 1.0) + (0.0 if hub.source == "head" else _TOWER_TOP_PENALTY)


def _whole_components(
    owner: np.ndarray,
    blade: np.ndarray,
    labels: np.ndarray,
    flat_lab: np.ndarray,
    claimed: np.ndarray,
    cfg: SeparationConfig,
) -> None:
    """Per blade component: mostly claimed (``min_reached``), its unclaimed pixels take the hub of
    the nearest claimed pixel; else the whole component is an orphan (-1). Updates ``owner``."""
    counts = np.bincount(flat_lab, minlength=labels.max() + 1)
    hit = np.bincount(flat_lab[claimed], minlength=labels.max() + 1)
    orphan_comp = hit < cfg.min_reached * np.maximum(counts, 1)
    owner[orphan_comp[labels] & blade] = -1
    todo = blade & (owner < 0) & ~orphan_comp[labels]
    if todo.any():
        src = np.where(owner >= 0, 0, 1).astype(np.uint8)
        _, lab = cv2.distanceTransformWithLabels(src, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
        lut = np.full(int(lab.max()) + 1, -1, np.int32)
        zy, zx = np.nonzero(owner >= 0)
        lut[lab[zy, zx]] = owner[zy, zx]
        owner[todo] = lut[lab[todo]]


def _drop_weak_hubs(arc: np.ndarray, hubs: list[Hub], cfg: SeparationConfig) -> tuple[np.ndarray, np.ndarray]:
    """Best hub per pixel (``arc`` rows = hubs); a hub that wins fewer pixels than its own area is
    no rotor, and its pixels go to the next best hub. Returns ``(choice, claimed)``; ``arc`` is
    updated in place."""
    n = arc.shape[1]
    while True:
        choice = arc.argmin(axis=0)
        claimed = np.isfinite(arc[choice, np.arange(n)])
        wins = np.bincount(choice[claimed], minlength=len(hubs))
        weak = [
            k
            for k, hub in enumerate(hubs)
            if 0 < wins[k] < max(cfg.min_pixels, math.pi * hub.radius**2) and np.isfinite(arc[k]).any()
        ]
        if not weak:
            return choice, claimed
        arc[weak] = np.inf


def _radiates(ang: np.ndarray, r: np.ndarray, hub_radius: float, fan: float) -> bool:
    """Whether blades start at a point: near it (2-6 hub radii) they are seen as narrow arms.

    A point under a blade that crosses in front of it sees that blade as one wide fan.
    """
    ring = (r >= 2 * hub_radius) & (r <= 6 * hub_radius + 6)
    return bool(ring.any()) and float((ang[ring] <= fan).mean()) >= 0.5
