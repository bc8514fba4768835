"""Hubs: the rotor centres of a mask, found by rays.

Heads (nacelle + hub, the tower-class pixels left after :func:`wtkit.data.masks.towers.find_towers`)
are linked to the tower under them: a head touching a tower's top, or above it with a blade in
between, belongs to that tower (one head per tower); leftovers inside a tower's outline or under
a tower's bottom are pieces of the tower. The hub is the point of the head (and of its tower's
top rows: in front views the hub is no wider than the tower and the track runs through it) from
which rays inside the mask reach the most of every blade (:func:`_hub_score`), since blades
radiate from their hub. A tower whose top ends inside the image with a blade there but no head
also gets a hub at its top. The hub's radius is how far the mask extends around it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from wtkit.data.labels import Box
from wtkit.data.masks.axes import BladeAxes
from wtkit.data.masks.config import SeparationConfig
from wtkit.data.masks.pixels import box_of, components, union
from wtkit.data.masks.rays import reach
from wtkit.data.masks.towers import Tower, absorb, continue_tower, tower_above, tower_below, within_tower

_SAMPLE = 6000
"""Most blade pixels a hub candidate is scored on (a fixed subsample of the blade pixels)."""


@dataclass(frozen=True)
class Hub:
    """A rotor centre found in the mask.

    Attributes:
        x, y: the hub centre (pixel coordinates, continuous).
        radius: estimated hub radius (px).
        source: ``"head"`` (a nacelle/hub blob) or ``"tower-top"`` (the top of a tower).
        tower: index into :attr:`MaskInstances.towers` of the hub's tower, or None.
    """

    x: float
    y: float
    radius: float
    source: str
    tower: int | None


@dataclass(frozen=True)
class _Sample:
    """The blade pixels hub candidates are scored on, and the axes of their components."""

    ys: np.ndarray
    xs: np.ndarray
    axes: BladeAxes


def find_hubs(
    head: np.ndarray,
    towers: list[Tower],
    blade: np.ndarray,
    blade_labels: np.ndarray,
    filled: np.ndarray,
    cfg: SeparationConfig,
) -> list[Hub]:
    """The hubs of the heads and of the tower tops without a head.

    Head pieces that turn out to be tower are added to their tower (``towers`` is updated).

    Args:
        head: bool (H, W), the head pixels.
        towers: the towers of the mask.
        blade: bool (H, W), the blade pixels.
        blade_labels: int (H, W), the blade components' labels.
        filled: bool (H, W), blade or tower pixels with painting seams closed.
        cfg: thresholds.
    """
    inscribed = cv2.distanceTransform(filled.view(np.uint8), cv2.DIST_L2, 5)
    by, bx = np.nonzero(blade)
    if by.size > _SAMPLE:  # a fixed subsample is plenty to score hub positions
        step = by.size // _SAMPLE + 1
        by, bx = by[::step], bx[::step]
    sample = _Sample(by, bx, BladeAxes.build(blade_labels[by, bx], bx, by, min_pixels=10))
    hubs, with_head = _head_hubs(head, towers, filled, inscribed, sample, cfg)
    hubs += _tower_top_hubs(towers, with_head, blade, filled, inscribed, sample, cfg)
    return _distinct(hubs)


def _head_hubs(
    head: np.ndarray,
    towers: list[Tower],
    filled: np.ndarray,
    inscribed: np.ndarray,
    sample: _Sample,
    cfg: SeparationConfig,
) -> tuple[list[Hub], set[int]]:
    """One hub per head (the largest head of a tower wins); returns the hubs and the towers with a head."""
    labels, comps = components(head, cfg.min_pixels)
    tower_id = np.full(head.shape, -1, np.int32)
    for ti, t in enumerate(towers):
        for r, a, b in t.mask_slices:
            tower_id[r, a:b] = ti
    hubs: list[Hub] = []
    towers_with_head: set[int] = set()
    head_size: dict[int, tuple[int, Hub]] = {}  # tower -> (pixels, hub) of its largest head
    for k, ys, xs in comps:
        bx = box_of(ys, xs)
        side = min(bx[2] - bx[0], bx[3] - bx[1])
        tower, piece = _tower_of_head(labels, k, ys, xs, tower_id, towers, filled)
        if piece:
            continue
        allowed = np.zeros(head.shape, bool)
        allowed[ys, xs] = True
        region = bx
        if tower is None:
            tower = tower_below(bx, towers, filled)
            if tower is not None:
                towers_with_head.add(tower)
                continue_tower(towers[tower], ys, xs, cfg)
        else:
            towers_with_head.add(tower)
            t = towers[tower]
            for row, a, b in t.mask_slices:  # the hub may sit on the tower's top rows (front views)
                if row <= t.top[1] + 2 * t.top_width:
                    allowed[row, a:b] = True
                    region = union(region, (a, row, b, row + 1))
        hx, hy = _best_hub_point(region, allowed, filled, sample, cfg)
        if tower is not None and tower in head_size and head_size[tower][0] >= ys.size:
            continue  # one head per tower: a sliver beside a bigger head is not another hub
        if tower is not None and tower in head_size:
            hubs.remove(head_size[tower][1])
        hub = Hub(hx, hy, _hub_radius(inscribed, hx, hy, side / 2.0), "head", tower)
        hubs.append(hub)
        if tower is not None:
            head_size[tower] = (ys.size, hub)
    return hubs, towers_with_head


def _tower_of_head(
    labels: np.ndarray,
    k: int,
    ys: np.ndarray,
    xs: np.ndarray,
    tower_id: np.ndarray,
    towers: list[Tower],
    filled: np.ndarray,
) -> tuple[int | None, bool]:
    """The tower a head sits on, if it touches one at its top, and whether the head is a piece of
    a tower instead (then added to that tower).

    Args:
        labels: the head components' label image; the head is component ``k``, pixels ``(ys, xs)``.
        tower_id: int32 (H, W), the tower index of every tower pixel (-1 elsewhere).
    """
    h, w = labels.shape
    bx = box_of(ys, xs)
    x1, y1, x2, y2 = max(0, bx[0] - 1), max(0, bx[1] - 1), min(w, bx[2] + 1), min(h, bx[3] + 1)
    ring = cv2.dilate((labels[y1:y2, x1:x2] == k).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    touching = tower_id[y1:y2, x1:x2][ring]
    touching = touching[touching >= 0]
    if touching.size:
        counts = np.bincount(touching)
        touched = [int(ti) for ti in np.flatnonzero(counts)]
        at_top = [ti for ti in touched if float(ys.mean()) <= towers[ti].top[1] + max(3.0, towers[ti].top_width)]
        if at_top:
            return max(at_top, key=lambda ti: counts[ti]), False
        part_of = [ti for ti in touched if within_tower(ys, xs, towers[ti])]
        if part_of:  # a piece of the tower itself (its base, a bump the tracking left)
            absorb(towers[part_of[0]], ys, xs)
            return None, True
        return None, False
    above = tower_above(bx, towers, filled)
    if above is not None:  # the tower's lower piece under a blade that crosses in front
        absorb(towers[above], ys, xs)
        return None, True
    return None, False


def _tower_top_hubs(
    towers: list[Tower],
    with_head: set[int],
    blade: np.ndarray,
    filled: np.ndarray,
    inscribed: np.ndarray,
    sample: _Sample,
    cfg: SeparationConfig,
) -> list[Hub]:
    """A hub at the top of every tower without a head whose top is in the image with a blade there."""
    h, w = blade.shape
    hubs = []
    for ti, t in enumerate(towers):
        if ti in with_head or not t.top_in_image:
            continue
        tx, ty = t.top
        r = max(1.0, 0.6 * t.top_width)
        d = int(math.ceil(2 * r)) + 1
        x1, y1, x2, y2 = max(0, int(tx) - d), max(0, int(ty) - d), min(w, int(tx) + d + 1), min(h, int(ty) + d + 1)
        if not blade[y1:y2, x1:x2].any():  # no blade at the top: the rotor is elsewhere or not painted
            continue
        top = np.zeros(blade.shape, bool)
        for row, a, b in t.mask_slices:
            if row <= ty + 2 * r:
                top[row, a:b] = True
        hx, hy = _best_hub_point((x1, y1, x2, y2), top, filled, sample, cfg)
        hubs.append(Hub(hx, hy, _hub_radius(inscribed, hx, hy, r), "tower-top", ti))
    return hubs


def _distinct(hubs: list[Hub]) -> list[Hub]:
    """Drop a hub that lies within two radii of an earlier one (one head split in two pieces)."""
    out: list[Hub] = []
    for hub in hubs:
        if all(math.hypot(hub.x - o.x, hub.y - o.y) >= max(2 * hub.radius, 2 * o.radius, 6.0) for o in out):
            out.append(hub)
    return out


def _hub_radius(inscribed: np.ndarray, x: float, y: float, cap: float) -> float:
    """The hub's radius: how far the mask extends around its centre (the spinner and blade roots),
    at most ``cap`` (half the head's smaller side)."""
    h, w = inscribed.shape
    d = float(inscribed[min(h - 1, max(0, int(y))), min(w - 1, max(0, int(x)))])
    return max(1.0, min(d, cap))


def _best_hub_point(
    region: Box, allowed: np.ndarray, filled: np.ndarray, sample: _Sample, cfg: SeparationConfig
) -> tuple[float, float]:
    """The point of ``allowed`` (near ``region``) from which rays reach the most blade pixels.

    Blades radiate from their hub, so from the true hub every blade is seen along rays inside
    the mask; from a point off the hub, parts of the blades are hidden behind background. The
    hub is painted as tower, so candidates are limited to ``allowed`` (the head's pixels, grown by
    2 px): a point inside a large blade would see all of that blade. Blades that the point lies
    beside the middle of (:class:`~wtkit.data.masks.axes.BladeAxes`) do not count. Candidates: a
    5x5 grid over the region grown by a quarter, and up to 24 head pixels that touch blades (blade
    roots meet the hub); then a finer 5x5 grid around the best.
    """
    by, bx, axes = sample.ys, sample.xs, sample.axes
    h, w = allowed.shape
    x1, y1, x2, y2 = region
    gx, gy = 0.25 * (x2 - x1) + 1, 0.25 * (y2 - y1) + 1
    lo_x, hi_x, lo_y, hi_y = x1 - gx, x2 + gx, y1 - gy, y2 + gy
    cx, cy = (x1 + x2) / 2.0, (y1 + y2) / 2.0
    if by.size == 0:
        return cx, cy
    side = max(2.0, min(x2 - x1, y2 - y1))
    reach_r = max(6.0 * side, 60.0)
    near = np.hypot(bx + 0.5 - cx, by + 0.5 - cy) <= reach_r + max(x2 - x1, y2 - y1)
    px, py, pc = bx[near], by[near], axes.comp[near]
    if px.size == 0:
        return cx, cy
    ry1, ry2 = max(0, int(y1) - 3), min(h, int(y2) + 3)
    rx1, rx2 = max(0, int(x1) - 3), min(w, int(x2) + 3)
    ok = cv2.dilate(allowed[ry1:ry2, rx1:rx2].astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    grid = [(float(x), float(y)) for x in np.linspace(lo_x, hi_x, 5) for y in np.linspace(lo_y, hi_y, 5)]
    blade_crop = np.zeros(ok.shape, np.uint8)
    inside = (by >= ry1) & (by < ry2) & (bx >= rx1) & (bx < rx2)
    blade_crop[by[inside] - ry1, bx[inside] - rx1] = 1
    cy_, cx_ = np.nonzero(ok & (cv2.dilate(blade_crop, np.ones((7, 7), np.uint8)) > 0))
    if cy_.size:
        pick = np.linspace(0, cy_.size - 1, min(cy_.size, 24)).astype(int)
        grid += [(float(cx_[i] + rx1) + 0.5, float(cy_[i] + ry1) + 0.5) for i in pick]
    best = (-1.0, cx, cy)
    for level in range(2):
        for x, y in grid:
            ix, iy = int(x) - rx1, int(y) - ry1
            if not (0 <= iy < ok.shape[0] and 0 <= ix < ok.shape[1] and ok[iy, ix]):
                continue
            crossed = axes.crossed(x, y)
            keep = ~np.isin(pc, list(crossed)) if crossed else slice(None)
            score = _hub_score(filled, x, y, px[keep], py[keep], pc[keep], cfg.ray_gap)
            if score > best[0]:
                best = (score, x, y)
        if level == 0:
            sx, sy = (x2 - x1) / 16.0 + 0.5, (y2 - y1) / 16.0 + 0.5
            grid = [(best[1] + i * sx, best[2] + j * sy) for i in range(-2, 3) for j in range(-2, 3)]
    return best[1], best[2]


def _hub_score(
    filled: np.ndarray, x: float, y: float, px: np.ndarray, py: np.ndarray, pc: np.ndarray, gap: int
) -> float:
    """How well the blade pixels ``(px, py)`` (components ``pc``) radiate from ``(x, y)``.

    Each blade component counts by the fraction of it that rays from the point reach inside
    ``filled`` (a small blade counts as much as a large one, so the point that sees every blade
    wins over one that sees all of the biggest), components under 50 px proportionally less;
    the reached pixel count breaks ties.
    """
    if px.size == 0:
        return 0.0
    r, theta = np.hypot(px + 0.5 - x, py + 0.5 - y), np.mod(np.arctan2(py + 0.5 - y, px + 0.5 - x), 2 * math.pi)
    dist, n_ang = reach(filled, x, y, 2.0, float(r.max()) + 2, gap, n_ang=360)
    a = np.minimum((theta * n_ang / (2 * math.pi)).astype(np.int64), n_ang - 1)
    hit = r <= dist[a]
    _, inv, total = np.unique(pc, return_inverse=True, return_counts=True)
    got = np.bincount(inv, weights=hit, minlength=total.size)
    return float((got / total * np.minimum(1.0, total / 50.0)).sum()) + 1e-6 * float(hit.sum())
