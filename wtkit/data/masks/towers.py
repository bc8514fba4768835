"""Towers: tall runs of tower-class pixels tracked bottom-up, pieces cut by a blade rejoined,
and how a head (nacelle + hub) relates to the towers around it.

Each connected tower-class component is run-length encoded row by row and tracked from the
bottom up (:func:`find_towers`); a track continues while the row's run stays narrower than
``head_ratio`` times the track's running width and ends where the run widens (the nacelle) or
vanishes, or where something thinner stands on it. A row narrowed because a blade covers part of
the tower continues the track. Pieces of one tower cut by a blade in front of it are joined when
they line up and the gap between them is blade or tower; a joined track at least
``tower_aspect`` times taller than wide (``tower_aspect_cut`` when it leaves the image at the
bottom) is a tower. The tower-class pixels left over are the heads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wtkit.data.labels import Box
from wtkit.data.masks.config import SeparationConfig
from wtkit.data.masks.pixels import box_of, components, runs, segment_fill, union


@dataclass
class Tower:
    """A tower found in the mask (its box grows when head pieces turn out to be tower).

    Attributes:
        box: half-open pixel box of the tower (the nacelle excluded).
        pixels: tower pixels.
        top: centre ``(x, y)`` of the top run.
        top_width: median width of the top tenth of the rows.
        width: median width of the rows.
        bottom: centre ``(x, y)`` of the bottom run.
        top_in_image: whether the top lies below the image's first row.
        mask_slices: the tracked runs ``(row, x0, x1)`` (x1 exclusive), absolute pixels.
    """

    box: Box
    pixels: int
    top: tuple[float, float]
    top_width: float
    width: float
    bottom: tuple[float, float]
    top_in_image: bool
    mask_slices: list[tuple[int, int, int]]


@dataclass
class _Track:
    """A vertical chain of runs, bottom row first (crop coordinates)."""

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

    def add(self, y: int, x0: int, x1: int, width: int) -> None:
        """Add the row ``y`` spanning ``[x0, x1)``, counted as ``width`` wide."""
        self.rows.append(y)
        self.x0.append(x0)
        self.x1.append(x1)
        self.widths.append(width)


def find_towers(tower_px: np.ndarray, filled: np.ndarray, cfg: SeparationConfig) -> tuple[list[Tower], np.ndarray]:
    """Towers (tracks of all tower-class components, pieces cut by blades joined) and the head
    mask (the tower-class pixels left).

    Args:
        tower_px: bool (H, W), the tower-class pixels.
        filled: bool (H, W), blade or tower pixels with painting seams closed.
        cfg: thresholds.
    """
    _, comps = components(tower_px, cfg.min_pixels)
    pieces: list[Tower] = []
    for _k, ys, xs in comps:
        y0, x0 = int(ys.min()), int(xs.min())
        crop = np.zeros((int(ys.max()) - y0 + 1, int(xs.max()) - x0 + 1), bool)
        crop[ys - y0, xs - x0] = True
        cover = filled[y0 : y0 + crop.shape[0], x0 : x0 + crop.shape[1]] & ~crop
        for t in _tower_tracks(crop, cover, cfg):
            slices = [(r + y0, a + x0, b + x0) for r, a, b in zip(t.rows, t.x0, t.x1, strict=True)]
            pieces.append(tower_from_slices(slices))
    towers = [t for t in _join_towers(pieces, filled, cfg) if _tall_enough(t, tower_px.shape[0], cfg)]
    head = tower_px.copy()
    for t in towers:
        for r, a, b in t.mask_slices:
            head[r, a:b] = False
    return towers, head


def _tower_tracks(crop: np.ndarray, cover: np.ndarray, cfg: SeparationConfig) -> list[_Track]:
    """Vertical chains of runs of stable width in one tower-class component (crop coordinates),
    tracked bottom-up; at least ``min_tower_rows`` tall (whether tall enough for a tower is
    decided after pieces cut by blades are joined). ``cover``: blade pixels of the crop (a row
    that narrows because a blade covers part of the tower continues the track)."""
    rows, x0s, x1s = runs(crop)
    if rows.size == 0:
        return []
    starts = np.searchsorted(rows, np.arange(crop.shape[0] + 1))
    active: list[_Track] = []
    finished: list[_Track] = []
    for y in range(crop.shape[0] - 1, -1, -1):
        a, b = starts[y], starts[y + 1]
        row_runs = list(zip(x0s[a:b].tolist(), x1s[a:b].tolist(), strict=True))
        claimed = [False] * len(row_runs)
        still: list[_Track] = []
        for t in active:
            goes_on, took = _extend(t, y, row_runs, crop, cover, cfg)
            for k in took:
                claimed[k] = True
            (still if goes_on else finished).append(t)
        for k, (r0, r1) in enumerate(row_runs):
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


def _extend(
    t: _Track, y: int, row_runs: list[tuple[int, int]], crop: np.ndarray, cover: np.ndarray, cfg: SeparationConfig
) -> tuple[bool, list[int]]:
    """Continue the track ``t`` into row ``y`` (runs ``row_runs``) if the row belongs to it.

    Returns:
        ``(whether the track goes on, the indices of the runs it takes)``; a track that ends may
        still take the runs of a wide row (the nacelle above it), which then start no new track.
    """
    lo = min(t.x0[-1], int(np.median(t.x0[-15:]))) - 1  # the tower's recent extent: rows
    hi = max(t.x1[-1], int(np.median(t.x1[-15:]))) + 1  # that a blade partly covers stay in
    # every run under the track's last rows: a blade across the tower splits a row in pieces
    over = [k for k, (r0, r1) in enumerate(row_runs) if min(hi, r1) - max(lo, r0) > 0]
    if not over:
        return False, []
    r0, r1 = min(row_runs[k][0] for k in over), max(row_runs[k][1] for k in over)
    ref = t.ref_width()
    young = len(t.widths) < 4  # the first rows may be a sliver (an unpainted image edge)
    if not young and r1 - r0 < 0.6 * ref:
        gap = ~crop[y, max(0, lo + 1) : hi - 1]
        hidden = cover[y, max(0, lo + 1) : hi - 1][gap]
        if hidden.size == 0 or hidden.mean() < 0.5:  # narrower, and not because a blade covers it:
            return False, []  # something thinner stands above (a tower behind the top)
        t.add(y, r0, r1, t.widths[-1])  # the tower is as wide as below, partly hidden
        return True, over
    slow = len(t.widths) >= 10 and r1 - r0 > 1.2 * cfg.head_ratio * t.median_width() + 1
    if young or (r1 - r0 <= cfg.head_ratio * ref + 1 and not slow):
        t.wide = 0
        t.add(y, r0, r1, r1 - r0)
        return True, over
    t.wide += 1
    if t.wide > max(2, 0.25 * ref):  # the run stays wide: the tower ended below it
        return False, over
    c0, c1 = max(r0, t.x0[-1]), min(r1, t.x1[-1])  # a short bump: keep the tower's own columns
    t.add(y, c0, max(c1, c0 + 1), t.widths[-1])
    return True, over


def _tall_enough(t: Tower, image_height: int, cfg: SeparationConfig) -> bool:
    """A track is a tower when at least ``tower_aspect`` times taller than wide
    (``tower_aspect_cut`` when it leaves the image at the bottom)."""
    cut = t.box[3] >= image_height - 2
    aspect = cfg.tower_aspect_cut if cut else cfg.tower_aspect
    return t.box[3] - t.box[1] >= max(cfg.min_tower_rows, aspect * t.width)


def tower_from_slices(slices: list[tuple[int, int, int]]) -> Tower:
    """The tower made of the runs ``(row, x0, x1)`` (absolute pixels)."""
    rows = np.array([s[0] for s in slices])
    a = np.array([s[1] for s in slices])
    b = np.array([s[2] for s in slices])
    top_i, bot_i = int(np.argmin(rows)), int(np.argmax(rows))
    return Tower(
        box=(int(a.min()), int(rows.min()), int(b.max()), int(rows.max()) + 1),
        pixels=int((b - a).sum()),
        top=((a[top_i] + b[top_i]) / 2.0, float(rows[top_i])),
        top_width=float(np.median((b - a)[np.argsort(rows)[: max(1, len(rows) // 10)]])),
        width=float(np.median(b - a)),
        bottom=((a[bot_i] + b[bot_i]) / 2.0, float(rows[bot_i])),
        top_in_image=int(rows.min()) > 0,
        mask_slices=slices,
    )


def _end_span(t: Tower, bottom: bool) -> tuple[int, int]:
    """Columns ``[x0, x1)`` covered by a tower piece's lowest (or highest) 10 rows."""
    rows = [s[0] for s in t.mask_slices]
    edge = max(rows) if bottom else min(rows)
    near = [(a, b) for r, a, b in t.mask_slices if abs(r - edge) < 10]
    return min(a for a, _ in near), max(b for _, b in near)


def _join_towers(towers: list[Tower], any_px: np.ndarray, cfg: SeparationConfig) -> list[Tower]:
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
                if segment_fill(any_px, up.bottom, lo.top) < 0.9:
                    continue
                slices = up.mask_slices + lo.mask_slices
                towers[i] = tower_from_slices(slices)
                del towers[j]
                merged = True
                break
            if merged:
                break
    return towers


# ---------------------------------------------------------------------------------------------
# a head and the towers around it


def within_tower(ys: np.ndarray, xs: np.ndarray, t: Tower) -> bool:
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


def absorb(t: Tower, ys: np.ndarray, xs: np.ndarray) -> None:
    """Add a pixel set to a tower's box and pixel count."""
    t.box = union(t.box, box_of(ys, xs))
    t.pixels += int(ys.size)


def continue_tower(t: Tower, ys: np.ndarray, xs: np.ndarray, cfg: SeparationConfig) -> None:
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


def tower_above(box: Box, towers: list[Tower], filled: np.ndarray) -> int | None:
    """A tower whose bottom ends just above ``box``, aligned, with the gap inside the mask."""
    cx, top = (box[0] + box[2]) / 2.0, float(box[1])
    for ti, t in enumerate(towers):
        bx_, by_ = t.bottom
        gap = top - by_
        if -2 <= gap <= 4 * max(t.width, 4.0) and abs(bx_ - cx) <= max(t.width, 3.0):
            if segment_fill(filled, (bx_, by_), (bx_, top)) >= 0.6:
                return ti
    return None


def tower_below(box: Box, towers: list[Tower], filled: np.ndarray) -> int | None:
    """A tower whose top lies under a head, the gap between them inside the mask (a blade in front)."""
    cx, bottom = (box[0] + box[2]) / 2.0, float(box[3])
    best, best_gap = None, math.inf
    for ti, t in enumerate(towers):
        tx, ty = t.top
        gap = ty - bottom
        if gap < -2 or abs(tx - cx) > max((box[2] - box[0]) / 2.0, t.top_width):
            continue
        if gap < best_gap and segment_fill(filled, (tx, ty), (tx, bottom - 1)) >= 0.6:
            best, best_gap = ti, gap
    return best
