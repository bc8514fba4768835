"""Turbine instances (rotor, blade, tower boxes) from a semantic mask of real photographs.

A semantic mask says *what* a pixel is (background, blade, or tower with the nacelle and hub
painted as tower, as in the WTA dataset), not *which* turbine it belongs to. This module
separates instances as well as the mask allows, by the geometry of a turbine:

1. **Towers** are tall, thin, roughly vertical runs of tower pixels. Each connected tower-class
   component is run-length encoded row by row and tracked from the bottom up; a track continues
   while the row's run stays narrower than ``head_ratio`` times the track's running width and
   ends where the run widens (the nacelle) or vanishes. A track at least ``tower_aspect`` times
   taller than wide (``tower_aspect_cut`` when it leaves the image at the bottom) is a tower.
   Pieces of one tower cut by a blade in front of it are joined when they line up and the gap
   between them is blade or tower.
2. **Heads** (nacelle + hub) are the tower-class pixels left over. A head touching a tower's top,
   or above it with a blade in between, belongs to that tower (one head per tower); leftovers
   inside a tower's outline or under a tower's bottom are pieces of the tower.
3. **Hubs**: the point of the head (and of its tower's top rows: in front views the hub is no
   wider than the tower and the track runs through it) from which rays inside the mask reach
   the most of every blade (:func:`_hub_score`). A tower whose top ends inside the image with a
   blade there but no head also gets a hub at its top. The hub's radius is how far the mask
   extends around it.
4. **Blades to hubs**: a hub claims a blade pixel when the straight ray from the hub to it stays
   inside the blade-or-tower mask (seams of up to ``ray_gap`` px crossed), since blades radiate
   from their hub. Of several hubs, the one whose circle through the pixel has the shortest arc
   inside the blade wins (a blade's own hub sees it square to its length); a hub never claims a
   long straight blade it sits beside the middle of (:class:`_BladeAxes`); tower-top hubs only
   take what no head claims; a hub that wins less than its own area is dropped. Pixels of a
   component mostly claimed take the hub of the nearest claimed pixel.
5. **Blades of one rotor** are split by their angle around the hub: the angular histogram of the
   rotor's pixels (those beyond twice the hub radius) breaks into arms at empty sectors of at
   least ``arm_gap_deg``; slivers next to the hub join the nearest arm.
6. **Orphans**: blade components that no hub claims (the hub is out of the frame, hidden, or
   not painted) are one blade and one rotor each; collinear pieces of one blade cut by a tower
   are joined.

Boxes follow the synthetic labels (docs/dataset.md): ``rotor`` = hub + its blades (no nacelle),
``blade`` = one blade, ``tower`` = the tower without the nacelle. Boxes are half-open integer
pixel boxes ``(x1, y1, x2, y2)`` as in :mod:`wtkit.data.labels`. The thresholds are in pixels of
1920x1080 photographs (:class:`SeparationConfig`). What the masks cannot tell is listed in
docs/real-photos.md.

Everything here is pure (numpy/OpenCV in, dataclasses out).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from wtkit.data.labels import Box

ROTOR, BLADE, TOWER = 0, 1, 2
CLASS_NAMES: tuple[str, str, str] = ("rotor", "blade", "tower")


@dataclass(frozen=True)
class SeparationConfig:
    """Thresholds of the instance separation (pixels unless stated)."""

    blade_value: int = 1
    """Mask value of blade pixels."""
    tower_value: int = 2
    """Mask value of tower pixels (tower, nacelle and hub)."""
    min_pixels: int = 20
    """Blade or tower-class components smaller than this are ignored (mask noise)."""
    tower_aspect: float = 2.5
    """A track is a tower when its height is at least this many times its median width."""
    tower_aspect_cut: float = 1.2
    """The same for a track that leaves the image at its bottom edge."""
    min_tower_rows: int = 8
    """Fewest rows of a tower."""
    head_ratio: float = 1.5
    """A row run wider than this times the tower's running width ends the tower (the nacelle)."""
    ray_gap: int = 6
    """Longest gap (px) a hub's ray may cross inside the mask; the hub radius raises it."""
    arm_gap_deg: float = 3.0
    """Empty sector (degrees) that separates two blades of one rotor."""
    fan_deg: float = 70.0
    """An arm wider than this (degrees) is a fan: a hub looking at a blade from its side."""
    min_reached: float = 0.25
    """A blade component joins hubs when at least this fraction of it is reached by their rays."""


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
class Instance:
    """One labelled object.

    Attributes:
        class_id: 0 rotor, 1 blade, 2 tower.
        box: half-open pixel box ``(x1, y1, x2, y2)``.
        pixels: mask pixels of the object (for a rotor, its blade pixels).
        turbine: turbine index within the image; the rotor, blades and tower of one turbine
            share it (as far as the mask tells).
        blade: blade index within its rotor (blades only).
        source: how it was found: ``hub`` (blades assigned to a hub), ``orphan`` (no hub
            reaches it) or ``tower``.
    """

    class_id: int
    box: Box
    pixels: int
    turbine: int
    blade: int | None = None
    source: str = "hub"


@dataclass(frozen=True)
class MaskInstances:
    """Result of :func:`separate_instances`.

    Attributes:
        instances: rotor, blade and tower instances, grouped by turbine.
        hubs: the hubs found (with or without blades).
        towers: box of every tower (index = ``Hub.tower``).
        blade_owner: int32 (H, W): per blade pixel the index of its rotor in ``rotors`` order
            (-1 elsewhere); for pictures and tests.
    """

    instances: tuple[Instance, ...]
    hubs: tuple[Hub, ...]
    towers: tuple[Box, ...]
    blade_owner: np.ndarray = field(repr=False)

    def boxes(self, class_id: int) -> list[Box]:
        """The boxes of one class, in instance order."""
        return [i.box for i in self.instances if i.class_id == class_id]


# ---------------------------------------------------------------------------------------------
# small helpers


def _box_of(ys: np.ndarray, xs: np.ndarray) -> Box:
    return int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1


def _union(a: Box, b: Box) -> Box:
    return min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])


def _components(binary: np.ndarray, min_pixels: int) -> tuple[np.ndarray, list[tuple[int, np.ndarray, np.ndarray]]]:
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


def _runs(crop: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Horizontal runs of a boolean crop: ``(row, x0, x1)`` (x1 exclusive), row-major order."""
    padded = np.zeros((crop.shape[0], crop.shape[1] + 2), np.int8)
    padded[:, 1:-1] = crop
    d = np.diff(padded, axis=1)
    rs, x0 = np.nonzero(d == 1)
    re, x1 = np.nonzero(d == -1)
    assert (rs == re).all()
    return rs, x0, x1


# ---------------------------------------------------------------------------------------------
# 1-2. towers and heads


@dataclass
class _Track:
    rows: list[int]
    x0: list[int]
    x1: list[int]
    widths: list[int]
    wide: int = 0  # consecutive wide rows seen at the current top
    done: bool = False

    def ref_width(self) -> float:
        return float(np.median(self.widths[-9:]))  # the running width: towers taper

    def height(self) -> int:
        return self.rows[0] - self.rows[-1] + 1

    def median_width(self) -> float:
        return float(np.median(self.widths))


def _tower_tracks(crop: np.ndarray, cover: np.ndarray, cfg: SeparationConfig) -> list[_Track]:
    """Vertical chains of runs of stable width in one tower-class component (crop coordinates),
    tracked bottom-up; at least ``min_tower_rows`` tall (whether tall enough for a tower is
    decided after pieces cut by blades are joined). ``cover``: blade pixels of the crop (a row
    that narrows because a blade covers part of the tower continues the track)."""
    rows, x0s, x1s = _runs(crop)
    if rows.size == 0:
        return []
    starts = np.searchsorted(rows, np.arange(crop.shape[0] + 1))
    active: list[_Track] = []
    finished: list[_Track] = []
    for y in range(crop.shape[0] - 1, -1, -1):
        a, b = starts[y], starts[y + 1]
        runs = list(zip(x0s[a:b].tolist(), x1s[a:b].tolist(), strict=True))
        claimed = [False] * len(runs)
        still: list[_Track] = []
        for t in active:
            lo = min(t.x0[-1], int(np.median(t.x0[-15:]))) - 1  # the tower's recent extent: rows
            hi = max(t.x1[-1], int(np.median(t.x1[-15:]))) + 1  # that a blade partly covers stay in
            # every run under the track's last rows: a blade across the tower splits a row in pieces
            over = [k for k, (r0, r1) in enumerate(runs) if min(hi, r1) - max(lo, r0) > 0]
            if not over:
                finished.append(t)
                continue
            r0, r1 = min(runs[k][0] for k in over), max(runs[k][1] for k in over)
            ref = t.ref_width()
            young = len(t.widths) < 4  # the first rows may be a sliver (an unpainted image edge)
            if not young and r1 - r0 < 0.6 * ref:
                gap = ~crop[y, max(0, lo + 1) : hi - 1]
                hidden = cover[y, max(0, lo + 1) : hi - 1][gap]
                if hidden.size == 0 or hidden.mean() < 0.5:  # narrower, and not because a blade covers it:
                    finished.append(t)  # something thinner stands above (a tower behind the top)
                    continue
                t.rows.append(y)
                t.x0.append(r0)
                t.x1.append(r1)
                t.widths.append(t.widths[-1])  # the tower is as wide as below, partly hidden
                for k in over:
                    claimed[k] = True
                still.append(t)
                continue
            for k in over:
                claimed[k] = True
            slow = len(t.widths) >= 10 and r1 - r0 > 1.2 * cfg.head_ratio * t.median_width() + 1
            if young or (r1 - r0 <= cfg.head_ratio * ref + 1 and not slow):
                t.wide = 0
                t.rows.append(y)
                t.x0.append(r0)
                t.x1.append(r1)
                t.widths.append(r1 - r0)
                still.append(t)
                continue
            t.wide += 1
            if t.wide > max(2, 0.25 * ref):  # the run stays wide: the tower ended below it
                finished.append(t)
                continue
            c0, c1 = max(r0, t.x0[-1]), min(r1, t.x1[-1])  # a short bump: keep the tower's own columns
            t.rows.append(y)
            t.x0.append(c0)
            t.x1.append(max(c1, c0 + 1))
            t.widths.append(t.widths[-1])
            still.append(t)
        for k, (r0, r1) in enumerate(runs):
            if not claimed[k]:
                still.append(_Track([y], [r0], [r1], [r1 - r0]))
        active = still
    finished.extend(active)
    out = []
    for t in finished:
        while t.wide and len(t.rows) > 1:  # drop tentative wide rows at the top
            for lst in (t.rows, t.x0, t.x1, t.widths):
                lst.pop()
            t.wide -= 1
        if t.height() >= cfg.min_tower_rows:
            out.append(t)
    return out


def _tall_enough(t: _Tower, image_height: int, cfg: SeparationConfig) -> bool:
    """A track is a tower when at least ``tower_aspect`` times taller than wide
    (``tower_aspect_cut`` when it leaves the image at the bottom)."""
    cut = t.box[3] >= image_height - 2
    aspect = cfg.tower_aspect_cut if cut else cfg.tower_aspect
    return t.box[3] - t.box[1] >= max(cfg.min_tower_rows, aspect * t.width)


@dataclass
class _Tower:
    box: Box
    pixels: int
    top: tuple[float, float]  # centre of the top run
    top_width: float
    width: float  # median width
    bottom: tuple[float, float]
    top_in_image: bool
    mask_slices: list[tuple[int, int, int]]  # (row, x0, x1) absolute


def _towers_and_heads(
    tower_px: np.ndarray, filled: np.ndarray, cfg: SeparationConfig
) -> tuple[list[_Tower], np.ndarray]:
    """Towers (tracks of all tower-class components, pieces cut by blades joined) and the head
    mask (the tower-class pixels left)."""
    _, comps = _components(tower_px, cfg.min_pixels)
    pieces: list[_Tower] = []
    for _k, ys, xs in comps:
        y0, x0 = int(ys.min()), int(xs.min())
        crop = np.zeros((int(ys.max()) - y0 + 1, int(xs.max()) - x0 + 1), bool)
        crop[ys - y0, xs - x0] = True
        cover = filled[y0 : y0 + crop.shape[0], x0 : x0 + crop.shape[1]] & ~crop
        for t in _tower_tracks(crop, cover, cfg):
            slices = [(r + y0, a + x0, b + x0) for r, a, b in zip(t.rows, t.x0, t.x1, strict=True)]
            pieces.append(_tower_from_slices(slices))
    towers = [t for t in _join_towers(pieces, filled, cfg) if _tall_enough(t, tower_px.shape[0], cfg)]
    head = tower_px.copy()
    for t in towers:
        for r, a, b in t.mask_slices:
            head[r, a:b] = False
    return towers, head


def _tower_from_slices(slices: list[tuple[int, int, int]]) -> _Tower:
    rows = np.array([s[0] for s in slices])
    a = np.array([s[1] for s in slices])
    b = np.array([s[2] for s in slices])
    top_i, bot_i = int(np.argmin(rows)), int(np.argmax(rows))
    return _Tower(
        box=(int(a.min()), int(rows.min()), int(b.max()), int(rows.max()) + 1),
        pixels=int((b - a).sum()),
        top=((a[top_i] + b[top_i]) / 2.0, float(rows[top_i])),
        top_width=float(np.median((b - a)[np.argsort(rows)[: max(1, len(rows) // 10)]])),
        width=float(np.median(b - a)),
        bottom=((a[bot_i] + b[bot_i]) / 2.0, float(rows[bot_i])),
        top_in_image=int(rows.min()) > 0,
        mask_slices=slices,
    )


def _segment_fill(filled: np.ndarray, p: tuple[float, float], q: tuple[float, float]) -> float:
    """Fraction of the samples (1 px apart) on the segment p-q that are inside ``filled``."""
    n = max(2, int(math.hypot(q[0] - p[0], q[1] - p[1])) + 1)
    xs = np.clip(np.round(np.linspace(p[0], q[0], n)).astype(int), 0, filled.shape[1] - 1)
    ys = np.clip(np.round(np.linspace(p[1], q[1], n)).astype(int), 0, filled.shape[0] - 1)
    return float(filled[ys, xs].mean())


def _end_span(t: _Tower, bottom: bool) -> tuple[int, int]:
    """Columns ``[x0, x1)`` covered by a tower piece's lowest (or highest) 10 rows."""
    rows = [s[0] for s in t.mask_slices]
    edge = max(rows) if bottom else min(rows)
    near = [(a, b) for r, a, b in t.mask_slices if abs(r - edge) < 10]
    return min(a for a, _ in near), max(b for _, b in near)


def _join_towers(towers: list[_Tower], any_px: np.ndarray, cfg: SeparationConfig) -> list[_Tower]:
    """Merge pairs (upper, lower) whose axes line up and whose gap is blade or tower pixels."""
    towers = sorted(towers, key=lambda t: t.box[1])
    merged = True
    while merged:
        merged = False
        for i in range(len(towers)):
            for j in range(len(towers)):
                if i == j:
                    continue
                up, lo = towers[i], towers[j]
                if up.box[3] > lo.box[1] + 2:  # up must end above lo's top
                    continue
                if not 0.5 * lo.width - 1 <= up.width <= cfg.head_ratio * lo.width + 1:
                    continue  # not the same tower: a nacelle above it, or a thinner tower behind
                a0, a1 = _end_span(up, bottom=True)
                b0, b1 = _end_span(lo, bottom=False)
                if min(a1, b1) - max(a0, b0) < 0.5 * min(up.width, lo.width):
                    continue  # not in line
                if _segment_fill(any_px, up.bottom, lo.top) < 0.9:
                    continue
                slices = up.mask_slices + lo.mask_slices
                towers[i] = _tower_from_slices(slices)
                del towers[j]
                merged = True
                break
            if merged:
                break
    return towers


# ---------------------------------------------------------------------------------------------
# 3. hubs


def _straight(t: np.ndarray, p: np.ndarray, width: float) -> bool:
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
class _BladeAxes:
    """Principal axis of every blade component that is one long straight blade.

    A blade has its hub beyond one of its ends, on its axis; a point whose projection on the
    axis falls well inside the blade (a nacelle or tower that the blade crosses in front of) is
    not its hub. Components that are not long and thin (several blades joined at their hub) have
    no axis and never rule a point out.
    """

    comp: np.ndarray  # component label per pixel of the pixel list it was built from
    params: dict[int, tuple[float, float, float, float, float, float, float]]  # cx, cy, ux, uy, lo, hi, width

    @classmethod
    def build(cls, comp: np.ndarray, xs: np.ndarray, ys: np.ndarray, min_pixels: int = 50) -> _BladeAxes:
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
            if not _straight(t, -(px - cx) * uy + (py - cy) * ux, width):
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


def _find_hubs(
    head: np.ndarray,
    towers: list[_Tower],
    blade: np.ndarray,
    blade_labels: np.ndarray,
    filled: np.ndarray,
    cfg: SeparationConfig,
) -> list[Hub]:
    h, w = blade.shape
    labels, comps = _components(head, cfg.min_pixels)
    tower_id = np.full(blade.shape, -1, np.int32)
    for ti, t in enumerate(towers):
        for r, a, b in t.mask_slices:
            tower_id[r, a:b] = ti
    inscribed = cv2.distanceTransform(filled.view(np.uint8), cv2.DIST_L2, 5)
    by, bx_ = np.nonzero(blade)
    if by.size > 6000:  # a fixed subsample is plenty to score hub positions
        step = by.size // 6000 + 1
        by, bx_ = by[::step], bx_[::step]
    axes = _BladeAxes.build(blade_labels[by, bx_], bx_, by, min_pixels=10)
    hubs: list[Hub] = []
    towers_with_head: set[int] = set()
    head_size: dict[int, tuple[int, Hub]] = {}  # tower -> (pixels, hub) of its largest head
    for k, ys, xs in comps:
        bx = _box_of(ys, xs)
        side = min(bx[2] - bx[0], bx[3] - bx[1])
        x1, y1, x2, y2 = max(0, bx[0] - 1), max(0, bx[1] - 1), min(w, bx[2] + 1), min(h, bx[3] + 1)
        ring = cv2.dilate((labels[y1:y2, x1:x2] == k).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        touching = tower_id[y1:y2, x1:x2][ring]
        touching = touching[touching >= 0]
        tower: int | None = None
        if touching.size:
            counts = np.bincount(touching)
            touched = [int(ti) for ti in np.flatnonzero(counts)]
            at_top = [ti for ti in touched if float(ys.mean()) <= towers[ti].top[1] + max(3.0, towers[ti].top_width)]
            if at_top:
                tower = max(at_top, key=lambda ti: counts[ti])
            else:
                part_of = [ti for ti in touched if _within_tower(ys, xs, towers[ti])]
                if part_of:  # a piece of the tower itself (its base, a bump the tracking left)
                    _absorb(towers[part_of[0]], ys, xs)
                    continue
        else:
            above = _tower_above(bx, towers, filled)
            if above is not None:  # the tower's lower piece under a blade that crosses in front
                _absorb(towers[above], ys, xs)
                continue
        allowed = np.zeros(blade.shape, bool)
        allowed[ys, xs] = True
        region = bx
        if tower is None:
            tower = _tower_below(bx, towers, filled)
            if tower is not None:
                towers_with_head.add(tower)
                _continue_tower(towers[tower], ys, xs, cfg)
        else:
            towers_with_head.add(tower)
            t = towers[tower]
            for row, a, b in t.mask_slices:  # the hub may sit on the tower's top rows (front views)
                if row <= t.top[1] + 2 * t.top_width:
                    allowed[row, a:b] = True
                    region = _union(region, (a, row, b, row + 1))
        hx, hy = _best_hub_point(region, allowed, filled, by, bx_, axes, cfg)
        if tower is not None and tower in head_size and head_size[tower][0] >= ys.size:
            continue  # one head per tower: a sliver beside a bigger head is not another hub
        if tower is not None and tower in head_size:
            hubs.remove(head_size[tower][1])
        hub = Hub(hx, hy, _hub_radius(inscribed, hx, hy, side / 2.0), "head", tower)
        hubs.append(hub)
        if tower is not None:
            head_size[tower] = (ys.size, hub)
    for ti, t in enumerate(towers):
        if ti in towers_with_head or not t.top_in_image:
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
        hx, hy = _best_hub_point((x1, y1, x2, y2), top, filled, by, bx_, axes, cfg)
        hubs.append(Hub(hx, hy, _hub_radius(inscribed, hx, hy, r), "tower-top", ti))
    return _distinct(hubs)


def _distinct(hubs: list[Hub]) -> list[Hub]:
    """Drop a hub that lies within two radii of an earlier one (one head split in two pieces)."""
    out: list[Hub] = []
    for hub in hubs:
        if all(math.hypot(hub.x - o.x, hub.y - o.y) >= max(2 * hub.radius, 2 * o.radius, 6.0) for o in out):
            out.append(hub)
    return out


def _within_tower(ys: np.ndarray, xs: np.ndarray, t: _Tower) -> bool:
    """Whether most of a pixel set lies inside the tower's column span (widened by half its width)
    at the same heights: a piece of that tower, not another turbine's nacelle beside it."""
    y0, y1 = int(ys.min()), int(ys.max())
    margin = max(2.0, t.width)
    near = [(a, b) for row, a, b in t.mask_slices if y0 - margin <= row <= y1 + margin]
    if not near:
        return False
    lo = min(a for a, _ in near) - 0.5 * t.width
    hi = max(b for _, b in near) + 0.5 * t.width
    return float(((xs >= lo) & (xs < hi)).mean()) >= 0.7


def _absorb(t: _Tower, ys: np.ndarray, xs: np.ndarray) -> None:
    """Add a pixel set to a tower's box and pixel count."""
    t.box = _union(t.box, _box_of(ys, xs))
    t.pixels += int(ys.size)


def _continue_tower(t: _Tower, ys: np.ndarray, xs: np.ndarray, cfg: SeparationConfig) -> None:
    """Extend a tower's box up into a head above a blade that crosses in front of the tower: the
    head's bottom rows as wide as the tower's top are the tower's piece above the blade."""
    lo, hi = t.box[0] - 1, t.box[2] + 1
    top = t.box[1]
    for row in range(int(ys.max()), int(ys.min()) - 1, -1):
        cols = xs[ys == row]
        if cols.size == 0:
            break
        inside = cols[(cols >= lo) & (cols < hi)]
        if inside.size == 0 or cols.max() - cols.min() + 1 > cfg.head_ratio * t.top_width + 1:
            break
        top = row
    if top < t.box[1]:
        t.box = (t.box[0], top, t.box[2], t.box[3])


def _tower_above(box: Box, towers: list[_Tower], filled: np.ndarray) -> int | None:
    """A tower whose bottom ends just above ``box``, aligned, with the gap inside the mask."""
    cx, top = (box[0] + box[2]) / 2.0, float(box[1])
    for ti, t in enumerate(towers):
        bx_, by_ = t.bottom
        gap = top - by_
        if -2 <= gap <= 4 * max(t.width, 4.0) and abs(bx_ - cx) <= max(t.width, 3.0):
            if _segment_fill(filled, (bx_, by_), (bx_, top)) >= 0.6:
                return ti
    return None


def _hub_radius(inscribed: np.ndarray, x: float, y: float, cap: float) -> float:
    """The hub's radius: how far the mask extends around its centre (the spinner and blade roots),
    at most ``cap`` (half the head's smaller side)."""
    h, w = inscribed.shape
    d = float(inscribed[min(h - 1, max(0, int(y))), min(w - 1, max(0, int(x)))])
    return max(1.0, min(d, cap))


def _tower_below(box: Box, towers: list[_Tower], filled: np.ndarray) -> int | None:
    """A tower whose top lies under a head, the gap between them inside the mask (a blade in front)."""
    cx, bottom = (box[0] + box[2]) / 2.0, float(box[3])
    best, best_gap = None, math.inf
    for ti, t in enumerate(towers):
        tx, ty = t.top
        gap = ty - bottom
        if gap < -2 or abs(tx - cx) > max((box[2] - box[0]) / 2.0, t.top_width):
            continue
        if gap < best_gap and _segment_fill(filled, (tx, ty), (tx, bottom - 1)) >= 0.6:
            best, best_gap = ti, gap
    return best


def _best_hub_point(
    region: Box,
    allowed: np.ndarray,
    filled: np.ndarray,
    by: np.ndarray,
    bx: np.ndarray,
    axes: _BladeAxes,
    cfg: SeparationConfig,
) -> tuple[float, float]:
    """The point of ``allowed`` (near ``region``) from which rays reach the most blade pixels.

    Blades radiate from their hub, so from the true hub every blade is seen along rays inside
    the mask; from a point off the hub, parts of the blades are hidden behind background. The
    hub is painted as tower, so candidates are limited to ``allowed`` (the head's pixels, grown by
    2 px): a point inside a large blade would see all of that blade. Blades that the point lies
    beside the middle of (:class:`_BladeAxes`) do not count.
    """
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
    # candidates: a grid over the head, and the head's pixels that touch blades (blade roots meet
    # the hub), then a finer grid around the best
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
    reach, n_ang = _reach(filled, x, y, 2.0, float(r.max()) + 2, gap, n_ang=360)
    a = np.minimum((theta * n_ang / (2 * math.pi)).astype(np.int64), n_ang - 1)
    hit = r <= reach[a]
    _, inv, total = np.unique(pc, return_inverse=True, return_counts=True)
    got = np.bincount(inv, weights=hit, minlength=total.size)
    return float((got / total * np.minimum(1.0, total / 50.0)).sum()) + 1e-6 * float(hit.sum())


# ---------------------------------------------------------------------------------------------
# 4. rays from hubs


def _polar_samples(image: np.ndarray, x: float, y: float, n_ang: int, n_r: int) -> np.ndarray:
    """``image`` sampled on rays from ``(x, y)``: (n_ang, n_r) bool, False outside the image.

    Ray ``i`` has the angle ``(i + 0.5) * 2 pi / n_ang`` (image coordinates: 0 = +x, pi / 2 = +y,
    i.e. down); sample ``j`` lies ``j`` px from the origin, in pixel ``(floor(x'), floor(y'))``.
    """
    ang = (np.arange(n_ang, dtype=np.float32) + 0.5) * np.float32(2 * math.pi / n_ang)
    r = np.arange(n_r, dtype=np.float32)
    # pixel centres are at integer + 0.5 for remap's nearest neighbour: shift by -0.5 to floor
    map_x = np.float32(x - 0.5) + np.cos(ang)[:, None] * r[None, :]
    map_y = np.float32(y - 0.5) + np.sin(ang)[:, None] * r[None, :]
    src = image.view(np.uint8) if image.dtype == bool else image
    out = cv2.remap(
        src, map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0
    )
    return out > 0


def _reach(
    filled: np.ndarray, x: float, y: float, start_r: float, radius: float, gap: int, n_ang: int | None = None
) -> tuple[np.ndarray, int]:
    """Per angle bin, how far a ray from ``(x, y)`` stays inside ``filled``.

    Gaps of at most ``gap`` px are crossed, and the first ``start_r`` px count as inside (the
    hub). Returns ``(reach [n_ang] in px, n_ang)``; bin ``i`` covers angles
    ``[i, i + 1) * 2 pi / n_ang`` (see :func:`_polar_samples`).
    """
    if n_ang is None:
        n_ang = _n_angles(radius)
    n_r = int(math.ceil(radius)) + 2
    samples = _polar_samples(filled, x, y, n_ang, n_r)
    samples[:, : int(math.ceil(start_r)) + 1] = True
    g = gap + 1
    empty = (~samples).view(np.uint8)
    # full_gap[:, k]: samples k .. k + g - 1 are all empty (erosion along the ray, anchored at k)
    full_gap = cv2.erode(empty, np.ones((1, g), np.uint8), anchor=(0, 0), borderType=cv2.BORDER_CONSTANT, borderValue=1)
    first = np.where(full_gap.any(axis=1), full_gap.argmax(axis=1), n_r)
    return first.astype(np.int64), n_ang


def _n_angles(radius: float) -> int:
    return int(np.clip(math.ceil(2 * math.pi * radius / 3.0), 360, 1024))


def _arc_runs(polar: np.ndarray, empty_row: int) -> np.ndarray:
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


def _angles(xs: np.ndarray, ys: np.ndarray, hub: Hub) -> tuple[np.ndarray, np.ndarray]:
    dx, dy = xs + 0.5 - hub.x, ys + 0.5 - hub.y
    return np.hypot(dx, dy), np.mod(np.arctan2(dy, dx), 2 * math.pi)


def _arms(theta: np.ndarray, r: np.ndarray, hub_radius: float, cfg: SeparationConfig) -> tuple[np.ndarray, np.ndarray]:
    """Split pixels around a hub into arms by angle.

    Returns:
        ``(arm index per pixel, angular width in degrees per arm)``; arms are numbered
        counter-clockwise in image coordinates from angle 0 (the +x axis).
    """
    far = r >= 2.0 * hub_radius
    if far.sum() < max(1, 0.2 * len(r)):
        far = np.ones(len(r), bool)
    # bins at least 2 px wide at the typical radius: small rotors have too few pixels for 1 degree
    n_bins = int(np.clip(2 * math.pi * float(np.median(r[far])) / 2.0, 12, 360))
    bins = np.minimum((theta * n_bins / (2 * math.pi)).astype(np.int64), n_bins - 1)
    use = bins[far]
    hist = np.bincount(use, minlength=n_bins)
    occupied = hist > max(0, 0.002 * hist.sum())
    if not occupied.any():
        return np.zeros(len(theta), np.int64), np.array([0.0])
    gap = max(1, int(round(cfg.arm_gap_deg * n_bins / 360)))
    # circular runs of occupied bins separated by >= gap empty bins
    start = int(np.flatnonzero(~occupied)[0]) if (~occupied).any() else 0
    order = (np.arange(n_bins) + start) % n_bins
    arm_of_bin = np.full(n_bins, -1, np.int64)
    widths: list[int] = []
    current, empty_run = -1, gap
    for b in order:
        if occupied[b]:
            if empty_run >= gap or current < 0:
                current += 1
                widths.append(0)
            arm_of_bin[b] = current
            widths[current] += 1 + (empty_run if empty_run < gap else 0)
            empty_run = 0
        else:
            empty_run += 1
    # bins between arms go to the angularly nearest arm
    assigned = np.flatnonzero(arm_of_bin >= 0)
    if assigned.size < n_bins:
        missing = np.flatnonzero(arm_of_bin < 0)
        diff = np.abs(missing[:, None] - assigned[None, :])
        diff = np.minimum(diff, n_bins - diff)
        arm_of_bin[missing] = arm_of_bin[assigned[diff.argmin(axis=1)]]
    deg = np.array(widths, np.float64) * 360.0 / n_bins
    return arm_of_bin[bins], deg


def _merge_stubs(arm: np.ndarray, theta: np.ndarray, r: np.ndarray, hub_radius: float) -> np.ndarray:
    """Give stubs (a sliver of a blade root next to the hub: under 10 % of the rotor's pixels and
    within 4 hub radii) to the angularly nearest real arm."""
    labels = np.unique(arm)
    if labels.size < 2:
        return arm
    total, near = len(arm), 4.0 * hub_radius + 4.0
    stub = [a for a in labels if (arm == a).sum() < 0.1 * total and float(r[arm == a].max()) < near]
    real = [a for a in labels if a not in stub]
    if not stub or not real:
        return arm
    mean = {a: math.atan2(np.sin(theta[arm == a]).mean(), np.cos(theta[arm == a]).mean()) for a in labels}
    out = arm.copy()
    for a in stub:
        d = [abs((mean[a] - mean[b] + math.pi) % (2 * math.pi) - math.pi) for b in real]
        out[arm == a] = real[int(np.argmin(d))]
    return out


def _arms_by_component(arm: np.ndarray, comp: np.ndarray, far: np.ndarray) -> np.ndarray:
    """A blade component whose pixels away from the hub all lie in one arm is that arm entirely
    (its root next to the hub too, where angles around an imprecise hub centre mislead)."""
    out = arm.copy()
    for c in np.unique(comp):
        sel = comp == c
        arms = np.unique(arm[sel & far])
        if arms.size == 1:
            out[sel] = arms[0]
    return out


def _assign_blades(blade: np.ndarray, filled: np.ndarray, hubs: list[Hub], cfg: SeparationConfig) -> np.ndarray:
    """Hub index per blade pixel (-1: no hub claims it).

    A hub claims a blade pixel when its ray to the pixel stays inside the mask. Of several hubs,
    the one whose circle through the pixel has the shortest arc inside the blade wins: the
    circle around a blade's own hub crosses the blade square to its length (the arc is the
    chord), a circle around any other point crosses it obliquely (a longer arc). Pixels seen
    under an angle wider than ``fan_deg`` are not claimed (except near the hub, where blade roots
    are wide). A hub on a tower top (no head painted) only claims pixels that no head claims.
    """
    owner = np.full(blade.shape, -1, np.int32)
    ys, xs = np.nonzero(blade)
    if not hubs or ys.size == 0:
        return owner
    n = ys.size
    arc = np.full((len(hubs), n), np.inf)
    fan = math.radians(cfg.fan_deg)
    for k, hub in enumerate(hubs):
        r, theta = _angles(xs, ys, hub)
        radius = float(r.max()) + 2
        gap = cfg.ray_gap + int(round(0.1 * hub.radius))
        reach, n_ang = _reach(filled, hub.x, hub.y, 2.0, radius, gap)
        polar = _polar_samples(blade, hub.x, hub.y, n_ang, int(math.ceil(radius)) + 2)
        polar &= np.arange(polar.shape[1])[None, :] < reach[:, None]
        runs = _arc_runs(polar, int(np.argmin(reach)))
        a = np.minimum((theta * n_ang / (2 * math.pi)).astype(np.int64), n_ang - 1)
        ri = np.minimum(r.astype(np.int64), polar.shape[1] - 1)
        width = np.maximum(np.maximum(runs[a, ri], runs[(a + 1) % n_ang, ri]), runs[(a - 1) % n_ang, ri])
        best_reach = np.maximum(np.maximum(reach[a], reach[(a + 1) % n_ang]), reach[(a - 1) % n_ang])
        ang = np.maximum(width, 1) * (2 * math.pi / n_ang)
        reached = r <= best_reach
        if hub.source == "tower-top" and not _radiates(ang[reached], r[reached], hub.radius, fan):
            continue  # a tower whose top is hidden by a blade crossing in front: no hub there
        ok = reached & ((ang <= fan) | (r <= 3 * hub.radius + 3))
        # a head (nacelle or hub painted) is surer than a tower top: tower tops take what heads leave
        arc[k, ok] = ang[ok] * np.maximum(r[ok], 1.0) + (0.0 if hub.source == "head" else 1e6)
    labels, _ = _components(blade, 1)
    flat_lab = labels[ys, xs]
    axes = _BladeAxes.build(flat_lab, xs, ys)
    for k, hub in enumerate(hubs):  # a hub beside the middle of a blade is not its hub
        for c in axes.crossed(hub.x, hub.y):
            arc[k, axes.comp == c] = np.inf
    choice, claimed = _drop_weak_hubs(arc, hubs, cfg)
    owner[ys[claimed], xs[claimed]] = choice[claimed]
    # whole components: mostly claimed -> the rest follows the nearest claimed pixel; else orphan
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
    return owner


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


# ---------------------------------------------------------------------------------------------
# 6. orphans


def _axis(ys: np.ndarray, xs: np.ndarray) -> tuple[float, float, float]:
    """Centroid and principal direction (radians, 0..pi) of a pixel set."""
    cx, cy = float(xs.mean()) + 0.5, float(ys.mean()) + 0.5
    if ys.size < 3:
        return cx, cy, 0.0
    cov = np.cov(np.stack([xs.astype(np.float64), ys.astype(np.float64)]))
    evals, evecs = np.linalg.eigh(cov)
    vx, vy = evecs[:, int(np.argmax(evals))]
    return cx, cy, math.atan2(vy, vx) % math.pi


def _orphan_groups(
    orphan: np.ndarray, filled: np.ndarray, cfg: SeparationConfig
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Pixel sets of orphan blades; collinear pieces (a blade cut by a tower) are joined."""
    _, comps = _components(orphan, cfg.min_pixels)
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
        return min(d, math.pi - d) < math.radians(10)

    for i in range(len(pieces)):
        for j in range(i + 1, len(pieces)):
            _, _, xi, yi, ai = pieces[i]
            _, _, xj, yj, aj = pieces[j]
            link = math.atan2(yj - yi, xj - xi) % math.pi
            aligned = close(ai, aj) and close(ai, link) and close(aj, link)
            if aligned and _segment_fill(filled, (xi, yi), (xj, yj)) >= 0.9:
                parent[find(j)] = find(i)
    groups: dict[int, list[int]] = {}
    for i in range(len(pieces)):
        groups.setdefault(find(i), []).append(i)
    return [
        (np.concatenate([pieces[i][0] for i in g]), np.concatenate([pieces[i][1] for i in g])) for g in groups.values()
    ]


# ---------------------------------------------------------------------------------------------
# the whole separation


def separate_instances(mask: np.ndarray, cfg: SeparationConfig | None = None) -> MaskInstances:
    """Rotor, blade and tower instances of one semantic mask.

    Args:
        mask: integer array (H, W): ``cfg.blade_value`` blade, ``cfg.tower_value`` tower (nacelle
            and hub included), anything else background.
        cfg: thresholds (defaults: :class:`SeparationConfig`).

    Returns:
        The instances, the hubs and towers found, and the blade pixels' owners.
    """
    cfg = cfg or SeparationConfig()
    if mask.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {mask.shape}")
    blade_all = mask == cfg.blade_value
    tower_all = mask == cfg.tower_value
    _, blade_comps = _components(blade_all, cfg.min_pixels)
    blade = np.zeros(mask.shape, bool)
    for _k, ys, xs in blade_comps:
        blade[ys, xs] = True
    # rays travel in the blade-or-tower mask with its painting seams (1-2 px) closed
    filled = cv2.morphologyEx((blade_all | tower_all).astype(np.uint8), cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)) > 0
    towers, head = _towers_and_heads(tower_all, filled, cfg)
    blade_labels, _ = _components(blade, 1)
    hubs = _find_hubs(head, towers, blade, blade_labels, filled, cfg)
    owner = _assign_blades(blade, filled, hubs, cfg)

    instances: list[Instance] = []
    rotor_owner = np.full(mask.shape, -1, np.int32)
    turbine_of_tower: dict[int, int] = {}
    n_turbines = 0
    n_rotors = 0
    for k, hub in enumerate(hubs):
        ys, xs = np.nonzero(owner == k)
        if ys.size < cfg.min_pixels:
            continue
        turbine = n_turbines
        n_turbines += 1
        if hub.tower is not None and hub.tower not in turbine_of_tower:
            turbine_of_tower[hub.tower] = turbine
        r, theta = _angles(xs, ys, hub)
        arm = _merge_stubs(_arms(theta, r, hub.radius, cfg)[0], theta, r, hub.radius)
        arm = _arms_by_component(arm, blade_labels[ys, xs], r >= 2.0 * hub.radius)
        blades = []
        for a in np.unique(arm):
            sel = arm == a
            if sel.sum() < cfg.min_pixels:
                continue
            blades.append((_box_of(ys[sel], xs[sel]), int(sel.sum())))
        hr = hub.radius
        hub_box = (
            max(0, int(math.floor(hub.x - hr))),
            max(0, int(math.floor(hub.y - hr))),
            min(mask.shape[1], int(math.ceil(hub.x + hr))),
            min(mask.shape[0], int(math.ceil(hub.y + hr))),
        )
        rotor_box = _union(_box_of(ys, xs), hub_box)
        instances.append(Instance(ROTOR, rotor_box, int(ys.size), turbine, None, "hub"))
        for bi, (bbox, px) in enumerate(blades):
            instances.append(Instance(BLADE, bbox, px, turbine, bi, "hub"))
        rotor_owner[ys, xs] = n_rotors
        n_rotors += 1
    for ys, xs in _orphan_groups(blade & (owner < 0), filled, cfg):
        turbine = n_turbines
        n_turbines += 1
        bbox = _box_of(ys, xs)
        instances.append(Instance(ROTOR, bbox, int(ys.size), turbine, None, "orphan"))
        instances.append(Instance(BLADE, bbox, int(ys.size), turbine, 0, "orphan"))
        rotor_owner[ys, xs] = n_rotors
        n_rotors += 1
    for ti, t in enumerate(towers):
        if t.pixels < cfg.min_pixels:
            continue
        turbine = turbine_of_tower.get(ti)
        if turbine is None:
            turbine = n_turbines
            n_turbines += 1
        box = t.box
        for hub in hubs:  # a hub on the tower's top rows (front view) hides the tower above its bottom
            if hub.tower == ti and box[1] < hub.y < box[3] and abs(hub.x - t.top[0]) <= max(t.top_width, 2.0):
                box = (box[0], min(max(box[1], int(hub.y + hub.radius)), box[3] - 1), box[2], box[3])
        instances.append(Instance(TOWER, box, t.pixels, turbine, None, "tower"))
    instances.sort(key=lambda i: (i.turbine, i.class_id, -1 if i.blade is None else i.blade))
    return MaskInstances(tuple(instances), tuple(hubs), tuple(t.box for t in towers), rotor_owner)
