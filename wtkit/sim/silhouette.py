"""Amodal silhouettes: project part pieces and count the pixels they cover (no extra render).

Occlusion is ignored on purpose: the result is the full (amodal) silhouette of an object,
including the part outside the image. Every part is covered by convex pieces (hulls of
consecutive mesh rings); their projections are scan-converted exactly into horizontal pixel
spans, sampled at the same points as pybullet's TinyRenderer samples its pixels (see
:data:`SAMPLE_OFFSET`), and the spans of an object are merged so overlapping pieces count once.
There is no canvas, so the cost grows with the object's height in pixels, not its area, and huge
or partly off-screen silhouettes are as cheap as small ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from wtkit.sim.camera import CameraParams

SAMPLE_OFFSET = (0.0, 1.0)
"""Where inside pixel ``(x, y)`` TinyRenderer samples coverage: the point ``(x + 0.0, y + 1.0)`` in image
coordinates (x right, y down, origin at the top-left corner), i.e. the pixel's bottom-left corner, not its
centre: it rasterises at integer positions of a bottom-up viewport. Measured against the renderer's
segmentation mask (no pixel of a part rendered outside its silhouette)."""

MAX_SPANS = 400_000  # scan-line budget per call; taller silhouettes are counted on a coarser grid


@dataclass(frozen=True)
class Silhouette:
    """Amodal extent of one object.

    Attributes:
        box: (x1, y1, x2, y2) float pixels of the full silhouette (may extend outside the image).
        px: silhouette pixel count including pixels outside the image.
        px_in_frame: silhouette pixel count inside the image.
    """

    box: tuple[float, float, float, float]
    px: int
    px_in_frame: int


def part_polygons(
    cam: CameraParams, world_vertices: np.ndarray, pieces: Sequence[np.ndarray]
) -> list[np.ndarray]:
    """Projected convex hulls (each (K, 2) float32 pixels) of a part's pieces in front of the camera.

    Args:
        cam: camera.
        world_vertices: (N, 3) world vertices of the part.
        pieces: vertex-index groups whose convex hulls cover the part (see ``Mesh.convex_pieces``).
            A piece with a vertex closer than the near plane is dropped.
    """
    uv, depth = cam.project(world_vertices)
    uv = uv.astype(np.float32)
    return [cv2.convexHull(uv[idx])[:, 0, :] for idx in pieces if depth[idx].min() > cam.near]


def hulls(uv: np.ndarray, depth: np.ndarray, ranges: np.ndarray, near: float) -> list[np.ndarray]:
    """Convex hulls of pieces given as contiguous vertex ranges of already projected vertices.

    Args:
        uv: (N, 2) float32 pixel coordinates.
        depth: (N,) planar depth (m).
        ranges: (P, 2) ``[start, stop)`` vertex ranges, one per piece.
        near: pieces with a vertex at or closer than this (m) are dropped.

    Returns:
        One (K, 2) float32 hull per kept piece.
    """
    if len(ranges) == 0:
        return []
    bounds = ranges.reshape(-1)
    closest = np.minimum.reduceat(np.append(depth, np.inf), bounds)[::2]
    keep = zip(ranges.tolist(), closest, strict=True)
    return [cv2.convexHull(uv[a:b])[:, 0, :] for (a, b), d in keep if d > near]


@dataclass(frozen=True)
class _Spans:
    """Pixel spans of convex polygons: row, first and last pixel (inclusive) per span, by polygon."""

    row: np.ndarray
    first: np.ndarray
    last: np.ndarray
    start: np.ndarray  # (P + 1,) span index range of each polygon


def _spans(
    pts: np.ndarray,
    counts: np.ndarray,
    first_v: np.ndarray,
    ymin: np.ndarray,
    ymax: np.ndarray,
    sample: tuple[float, float],
) -> _Spans:
    """Scan-convert convex polygons: pixel ``(x, y)`` is covered when its sample point is inside.

    Args:
        pts: (V, 2) float64 vertices of all polygons, polygon after polygon (each in hull order).
        counts, first_v: vertices per polygon and index of its first vertex, (P,).
        ymin, ymax: vertical extent per polygon, (P,).
        sample: the sample point of pixel ``(x, y)`` is ``(x + sx, y + sy)``; a point on a left/top
            edge is inside, on a right/bottom edge outside (half-open), so abutting pieces share
            no pixel.
    """
    sx, sy = sample
    n_poly = len(counts)
    nxt = np.arange(1, len(pts) + 1)
    nxt[first_v + counts - 1] = first_v
    x0, y0 = pts[:, 0], pts[:, 1]
    x1, y1 = x0[nxt], y0[nxt]
    pid = np.repeat(np.arange(n_poly), counts)
    # rows of each polygon: sample rows r with r + sy in [ymin, ymax)
    prow0 = np.ceil(ymin - sy).astype(np.int64)
    nrows = np.ceil(ymax - sy).astype(np.int64) - prow0
    start = np.concatenate([[0], np.cumsum(nrows)])
    n_spans = int(start[-1])
    # every sample row of a convex polygon crosses one downward and one upward edge
    r0 = np.ceil(np.minimum(y0, y1) - sy).astype(np.int64)
    n = np.ceil(np.maximum(y0, y1) - sy).astype(np.int64) - r0
    total = int(n.sum())
    xa = np.empty(n_spans)
    xb = np.empty(n_spans)
    if total:
        e = np.repeat(np.arange(len(pts)), n)
        r = r0[e] + (np.arange(total) - np.repeat(np.cumsum(n) - n, n))
        ex0, ey0 = x0[e], y0[e]
        x = ex0 + (r + sy - ey0) * ((x1[e] - ex0) / (y1[e] - ey0))
        pe = pid[e]
        key = start[pe] + (r - prow0[pe])
        down = y1[e] > ey0
        xa[key[down]] = x[down]
        up = ~down
        xb[key[up]] = x[up]
    span_pid = np.repeat(np.arange(n_poly), nrows)
    row = prow0[span_pid] + (np.arange(n_spans) - start[span_pid])
    first = np.ceil(np.minimum(xa, xb) - sx).astype(np.int64)
    last = np.ceil(np.maximum(xa, xb) - sx).astype(np.int64) - 1
    return _Spans(row, first, last, start)


def _union_counts(
    group: np.ndarray, row: np.ndarray, first: np.ndarray, last: np.ndarray, n: int
) -> np.ndarray:
    """Pixels covered by the union of the spans of each group (overlaps counted once), shape (n,)."""
    keep = last >= first
    if not keep.any():
        return np.zeros(n, np.int64)
    if not keep.all():
        group, row, first, last = group[keep], row[keep], first[keep], last[keep]
    lo = int(first.min())
    width = int(last.max()) - lo + 3
    r_lo = int(row.min())
    band = (group * (int(row.max()) - r_lo + 1) + (row - r_lo)) * width
    ka = band + (first - (lo - 1))
    kb = band + (last - (lo - 1))
    order = np.argsort(ka)
    ka, kb, group = ka[order], kb[order], group[order]
    prev = np.empty_like(kb)
    prev[0] = -1
    np.maximum.accumulate(kb[:-1], out=prev[1:])
    new = np.maximum(kb - np.maximum(ka - 1, prev), 0)
    return np.bincount(group, weights=new, minlength=n).astype(np.int64)


def rasterise_groups(
    cam: CameraParams,
    polygons: Sequence[np.ndarray],
    groups: Sequence[Sequence[int]],
    sample: tuple[float, float] = SAMPLE_OFFSET,
) -> list[Silhouette | None]:
    """Silhouettes of several objects made of shared polygons, in one pass.

    Args:
        cam: camera (image size).
        polygons: (K, 2) convex polygons in pixels, vertices in hull order.
        groups: per object, the indices of its polygons (an object may share polygons with others).
        sample: sample point inside a pixel (see :data:`SAMPLE_OFFSET`).

    Returns:
        One :class:`Silhouette` per group, ``None`` for a group without polygons.
    """
    out: list[Silhouette | None] = [None] * len(groups)
    if not polygons or not any(groups):
        return out
    w, h = cam.width, cam.height
    counts = np.fromiter((len(p) for p in polygons), np.int64, len(polygons))
    pts = np.concatenate(polygons).astype(np.float64)
    first_v = np.concatenate([[0], np.cumsum(counts)[:-1]])
    xmin, ymin = np.minimum.reduceat(pts, first_v).T
    xmax, ymax = np.maximum.reduceat(pts, first_v).T
    scale = 1
    height = float((ymax - ymin).sum()) + len(counts)
    if height > MAX_SPANS:  # a very close camera: count on a grid `scale` times coarser
        scale = int(np.ceil(height / MAX_SPANS))
        pts, ymin, ymax = pts / scale, ymin / scale, ymax / scale
        w, h = -(-w // scale), -(-h // scale)
    spans = _spans(pts, counts, first_v, ymin, ymax, sample)
    # spans of every (group, member polygon) pair
    member = np.fromiter((p for g in groups for p in g), np.int64)
    gid = np.repeat(np.arange(len(groups)), [len(g) for g in groups])
    lengths = np.diff(spans.start)[member]
    n_sel = int(lengths.sum())
    ends = np.cumsum(lengths)
    sel = np.repeat(spans.start[member] - (ends - lengths), lengths) + np.arange(n_sel)
    group = np.repeat(gid, lengths)
    row, first, last = spans.row[sel], spans.first[sel], spans.last[sel]
    total = _union_counts(group, row, first, last, len(groups))
    inside = (row >= 0) & (row < h)
    framed = _union_counts(
        group[inside], row[inside], np.maximum(first[inside], 0), np.minimum(last[inside], w - 1), len(groups)
    )
    k2 = scale * scale
    # amodal boxes: extent of the member polygons (full resolution)
    g_start = np.concatenate([[0], np.cumsum([len(g) for g in groups])[:-1]])
    nonempty = np.array([len(g) > 0 for g in groups])
    bx1 = np.minimum.reduceat(xmin[member], g_start[nonempty]) if member.size else []
    by1 = np.minimum.reduceat(ymin[member] * scale, g_start[nonempty]) if member.size else []
    bx2 = np.maximum.reduceat(xmax[member], g_start[nonempty]) if member.size else []
    by2 = np.maximum.reduceat(ymax[member] * scale, g_start[nonempty]) if member.size else []
    for j, g in enumerate(np.flatnonzero(nonempty)):
        box = (float(bx1[j]), float(by1[j]), float(bx2[j]), float(by2[j]))
        out[g] = Silhouette(box, int(total[g]) * k2, int(framed[g]) * k2)
    return out


def rasterise(cam: CameraParams, polygons: list[np.ndarray]) -> Silhouette | None:
    """Silhouette of the union of convex polygons (pixels); ``None`` when there are none."""
    if not polygons:
        return None
    return rasterise_groups(cam, polygons, [list(range(len(polygons)))])[0]


def coverage_mask(
    cam: CameraParams, polygons: Sequence[np.ndarray], sample: tuple[float, float] = SAMPLE_OFFSET
) -> np.ndarray:
    """(H, W) bool in-frame pixels covered by the polygons, sampled like :func:`rasterise_groups`."""
    mask = np.zeros((cam.height, cam.width), bool)
    if not polygons:
        return mask
    counts = np.fromiter((len(p) for p in polygons), np.int64, len(polygons))
    pts = np.concatenate(polygons).astype(np.float64)
    first_v = np.concatenate([[0], np.cumsum(counts)[:-1]])
    ys = pts[:, 1]
    ymin, ymax = np.minimum.reduceat(ys, first_v), np.maximum.reduceat(ys, first_v)
    s = _spans(pts, counts, first_v, ymin, ymax, sample)
    ok = (s.row >= 0) & (s.row < cam.height)
    starts, stops = np.maximum(s.first[ok], 0), np.minimum(s.last[ok], cam.width - 1)
    for r, a, b in zip(s.row[ok], starts, stops, strict=True):
        if b >= a:
            mask[r, a : b + 1] = True
    return mask
