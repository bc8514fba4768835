"""The leading edge on the depth image (step 5 of :mod:`wtkit.rl.perception`) and the blade pixels it is sought in.

The near depth layer (pixels closer than the closest point plus max(``layer_margin_m``,
``layer_margin_frac`` x closest)) or, on **blade pixels** (``oracle``: the main turbine's blades in
the segmentation mask, :func:`blade_regions_from_mask`; ``yolo``: the detector's blade boxes that
lie inside the tracked rotor's box, minus every tower box, :func:`blade_regions_from_boxes`), the
occluding outlines (:func:`occluding_edges`) give edge pixels, and ``cv2.HoughLinesP`` fits
segments. A segment is kept when the depth changes across it (a silhouette edge, not texture) and
it is a **leading** edge: along the span (within ``radial_tol_deg`` of the direction from the hub)
with the blade material behind it with respect to the rotor's motion (clockwise seen from upwind;
:func:`edge_kind`). The longest kept segment is returned (:func:`detect_leading_edge`); a feathered
rotor's leading edge is the longest blade's centre line (:func:`blade_centre_line`).

Pixels have the origin at the top-left, x right, y down; a line is four floats in pixels of the RGB
image; depths are planar metres.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np

from wtkit.rl.config import EdgeConfig

Line = tuple[float, float, float, float]


def _side_votes(image: np.ndarray, line: Any, probe: float, vote: Callable[[float, float], int]) -> int:
    """Which side of a segment ``vote`` prefers: +1 the left normal (-dy, dx), -1 the other, 0 neither.

    ``vote(a, b)`` compares the image values ``probe`` pixels either side (a on the left normal) at 3
    points along the segment, and returns +1, -1 or 0; points whose probes leave the image do not
    vote; a side needs 2 votes.
    """
    h, w = image.shape
    x1, y1, x2, y2 = (float(v) for v in line)
    length = math.hypot(x2 - x1, y2 - y1)
    nx, ny = -(y2 - y1) / length, (x2 - x1) / length
    votes = 0
    for t in (0.25, 0.5, 0.75):
        px, py = x1 + t * (x2 - x1), y1 + t * (y2 - y1)
        ax, ay = int(round(px + probe * nx)), int(round(py + probe * ny))
        bx, by = int(round(px - probe * nx)), int(round(py - probe * ny))
        if 0 <= ax < w and 0 <= ay < h and 0 <= bx < w and 0 <= by < h:
            votes += vote(float(image[ay, ax]), float(image[by, bx]))
    return 1 if votes >= 2 else -1 if votes <= -2 else 0


def _silhouette_side(layer: np.ndarray, line: Any, probe: float) -> int:
    """Which side of the segment the near layer (1) is on and the rest (0) is not (see :func:`_side_votes`)."""
    return _side_votes(layer, line, probe, lambda a, b: 0 if a == b else (1 if a > b else -1))


def edge_kind(line: Line, side: int, hub_xy: tuple[float, float], radial_tol_deg: float = 0.0) -> str:
    """Is a blade silhouette segment a leading edge, a trailing edge, or not along a blade at all?

    The rotor turns clockwise as seen from upwind (the side the drone inspects from), so in the
    image (x right, y down) a blade whose direction from the hub is ``u`` moves along
    ``m = (-u_y, u_x)``. A silhouette segment is the blade's leading edge when the blade material
    (the near layer, on side ``side`` of the segment, see :func:`_silhouette_side`) lies behind it
    with respect to that motion, its trailing edge when the material lies ahead.

    Args:
        line: (x1, y1, x2, y2) pixels.
        side: +1 when the material is on the segment's left normal (-dy, dx), -1 on the other side.
        hub_xy: the hub in pixels (only the side of the segment it lies on along the blade matters).
        radial_tol_deg: > 0: a segment more than this angle off the direction from the hub to its
            far end is ``"other"`` (hub, nacelle and tip outlines are not along the span).

    Returns:
        ``"leading"``, ``"trailing"`` or ``"other"``.
    """
    x1, y1, x2, y2 = line
    length = math.hypot(x2 - x1, y2 - y1)
    if length <= 0 or side == 0:
        return "other"
    dx, dy = (x2 - x1) / length, (y2 - y1) / length
    # the direction from the hub to the segment's far end: a leading edge offset from the blade's
    # axis by up to half a chord still points nearly at the hub from there
    first_farther = math.hypot(x1 - hub_xy[0], y1 - hub_xy[1]) > math.hypot(x2 - hub_xy[0], y2 - hub_xy[1])
    far = (x1, y1) if first_farther else (x2, y2)
    rx, ry = far[0] - hub_xy[0], far[1] - hub_xy[1]
    r = math.hypot(rx, ry)
    if r <= 1e-6:
        return "other"
    along = dx * rx / r + dy * ry / r
    if radial_tol_deg > 0 and abs(along) < math.cos(math.radians(radial_tol_deg)):
        return "other"
    ux, uy = (dx, dy) if along >= 0 else (-dx, -dy)  # the span direction, away from the hub
    mx, my = -uy, ux  # clockwise on screen
    nx, ny = -dy * side, dx * side  # towards the material
    return "leading" if nx * mx + ny * my < 0 else "trailing"


def _silhouette_lines(layer: np.ndarray, cfg: EdgeConfig, region: np.ndarray | None) -> np.ndarray:
    """Hough segments (n, 4) of the edges of a 0/1 depth layer, only edge pixels inside ``region``."""
    image = layer * np.uint8(255)
    if cfg.blur_ksize > 1:
        image = cv2.GaussianBlur(image, (cfg.blur_ksize, cfg.blur_ksize), 0)
    edges = cv2.Canny(image, cfg.canny_low, cfg.canny_high)
    if region is not None:
        edges[~region] = 0
    return _hough_segments(edges, cfg)


def _hough_segments(edges: np.ndarray, cfg: EdgeConfig) -> np.ndarray:
    """``cv2.HoughLinesP`` segments (n, 4) of an edge image with ``cfg``'s parameters (lengths and
    gaps as fractions of the image width)."""
    w = edges.shape[1]
    lines = cv2.HoughLinesP(
        edges,
        rho=1,
        theta=math.pi / 180.0,
        threshold=cfg.hough_threshold,
        minLineLength=max(2.0, cfg.min_line_frac * w),
        maxLineGap=max(1.0, cfg.max_gap_frac * w),
    )
    return np.zeros((0, 4), np.int32) if lines is None else np.asarray(lines).reshape(-1, 4)


def _longest_kept(
    lines: np.ndarray,
    side_of: Callable[[np.ndarray], int],
    cfg: EdgeConfig,
    hub_xy: tuple[float, float] | None,
    best: np.ndarray | None = None,
    best_len: float = 0.0,
    reject_deg: float = 0.0,
) -> tuple[np.ndarray | None, float]:
    """The longest of ``lines`` (or the ``best`` so far) that is a silhouette (``side_of`` != 0), not
    within ``reject_deg`` of vertical and, with a hub and ``cfg.leading_only``, a leading edge
    (:func:`edge_kind`); returns it and its length."""
    sin_reject = math.sin(math.radians(reject_deg))
    for line in lines:
        x1, y1, x2, y2 = (float(v) for v in line)
        length = math.hypot(x2 - x1, y2 - y1)
        if length <= best_len or (sin_reject > 0 and abs(x2 - x1) <= length * sin_reject):
            continue
        side = side_of(line)
        if side == 0:
            continue
        if hub_xy is not None and cfg.leading_only:
            if edge_kind((x1, y1, x2, y2), side, hub_xy, cfg.radial_tol_deg) != "leading":
                continue
        best, best_len = line, length
    return best, best_len


def detect_leading_edge(
    depth: np.ndarray,
    closest_m: float | None,
    cfg: EdgeConfig,
    far_m: float,
    regions: list[np.ndarray] | None = None,
    hub_xy: tuple[float, float] | None = None,
    feathered: bool = False,
) -> Line | None:
    """The leading edge: the longest silhouette line of a near depth layer on a blade (step 5).

    Args:
        depth: (H, W) finite depth in metres at the RGB resolution (after upsampling).
        closest_m: closest rotor distance (from the box crop); None uses the image minimum. It
            defines the near layer when ``regions`` is None.
        cfg: blur, Canny and Hough parameters.
        far_m: the value that stands for sky.
        regions: optional (H, W) boolean masks, one per blade (:func:`blade_regions_from_mask` or
            :func:`blade_regions_from_boxes`). Each blade gets its own near layer (from its own
            closest point: in an oblique view one blade can be many metres nearer than the
            others) and only edge pixels inside its mask are fitted, so the tower, the nacelle and
            other turbines cannot supply a line.
        hub_xy: optional hub position in pixels; when given (and ``cfg.leading_only``), only lines
            that :func:`edge_kind` calls leading edges are kept.
        feathered: the blades are pitched to feather (a parked rotor): the leading edge faces the
            upwind camera and runs along the middle of each blade, not along an outline; with
            ``regions`` the edge is then the blade's centre line (:func:`blade_centre_line`).

    Returns:
        (x1, y1, x2, y2) in pixels, or None when no line passes the filters.
    """
    if feathered and regions is not None:
        return _longest_centre_line(depth, cfg, far_m, regions)
    if regions is not None:
        return _longest_blade_edge(depth, cfg, regions, hub_xy)
    near = float(depth.min()) if closest_m is None else float(closest_m)
    if near >= far_m:
        return None
    margin = max(cfg.layer_margin_m, cfg.layer_margin_frac * near)
    layer = (depth < near + margin).astype(np.uint8)
    best, _ = _longest_kept(
        _silhouette_lines(layer, cfg, None),
        lambda ln: _silhouette_side(layer, ln, cfg.side_probe_px),
        cfg,
        hub_xy,
        reject_deg=cfg.reject_vertical_deg,  # the authors' filter belongs to the near-layer search
    )
    return None if best is None else _left_first(best)


def _left_first(line: Any) -> Line:
    """A segment as floats in a canonical order: left end first."""
    x1, y1, x2, y2 = (float(v) for v in line)
    if (x1, y1) > (x2, y2):
        x1, y1, x2, y2 = x2, y2, x1, y1
    return (x1, y1, x2, y2)


def occluding_edges(depth: np.ndarray, jump_m: float, jump_frac: float) -> np.ndarray:
    """Pixels on the near side of a depth step: the outline of whatever occludes what lies behind it.

    A pixel is marked (255) when a neighbour (3 x 3) is farther by more than
    max(``jump_m``, ``jump_frac`` x its depth). A blade against the sky, the ground or the tower
    behind it has such a step all along its outline; the round tower's own surface, a cut through a
    depth layer, or painted texture have none.
    """
    d = np.asarray(depth, dtype=np.float32)
    jump = cv2.dilate(d, np.ones((3, 3), np.uint8)) - d
    return (jump > np.maximum(np.float32(jump_m), np.float32(jump_frac) * d)).astype(np.uint8) * np.uint8(255)


def _depth_side(depth: np.ndarray, line: Any, probe: float, jump_m: float, jump_frac: float) -> int:
    """Which side of a segment is nearer across a depth step of more than max(``jump_m``,
    ``jump_frac`` x depth) (see :func:`_side_votes`)."""

    def vote(a: float, b: float) -> int:
        if abs(a - b) > max(jump_m, jump_frac * min(a, b)):
            return 1 if a < b else -1
        return 0

    return _side_votes(depth, line, probe, vote)


def _longest_blade_edge(
    depth: np.ndarray, cfg: EdgeConfig, regions: list[np.ndarray], hub_xy: tuple[float, float] | None
) -> Line | None:
    """The longest leading-edge segment of the occluding outlines inside the blade ``regions``."""
    outline = occluding_edges(depth, cfg.jump_m, cfg.jump_frac)

    def side_of(line: np.ndarray) -> int:
        return _depth_side(depth, line, cfg.side_probe_px, cfg.jump_m, cfg.jump_frac)

    best: np.ndarray | None = None
    best_len = 0.0
    for region in regions:
        edges = outline.copy()
        edges[~np.asarray(region, dtype=bool)] = 0
        best, best_len = _longest_kept(_hough_segments(edges, cfg), side_of, cfg, hub_xy, best, best_len)
    return None if best is None else _left_first(best)


def blade_centre_line(pixels: np.ndarray, min_length: float) -> Line | None:
    """The centre line of a blade's pixels: a robust (Huber) line fit through them, from the 2nd to
    the 98th percentile of their positions along it; None when shorter than ``min_length``."""
    pts = np.asarray(pixels, dtype=np.float32).reshape(-1, 2)
    if len(pts) < 10:
        return None
    vx, vy, x0, y0 = (float(v) for v in cv2.fitLine(pts, cv2.DIST_HUBER, 0, 0.01, 0.01).reshape(-1))
    t = (pts[:, 0] - x0) * vx + (pts[:, 1] - y0) * vy
    lo, hi = (float(v) for v in np.percentile(t, [2.0, 98.0]))
    if hi - lo < min_length:
        return None
    x1, y1, x2, y2 = x0 + lo * vx, y0 + lo * vy, x0 + hi * vx, y0 + hi * vy
    if (x1, y1) > (x2, y2):
        x1, y1, x2, y2 = x2, y2, x1, y1
    return (x1, y1, x2, y2)


def _longest_centre_line(depth: np.ndarray, cfg: EdgeConfig, far_m: float, regions: list[np.ndarray]) -> Line | None:
    """The longest blade centre line over ``regions``, each on its own near depth layer."""
    w = depth.shape[1]
    best: Line | None = None
    best_len = 0.0
    for region in regions:
        region = np.asarray(region, dtype=bool)
        if not region.any():
            continue
        near = float(depth[region].min())
        if near >= far_m:
            continue
        margin = max(cfg.layer_margin_m, cfg.layer_margin_frac * near)
        rows, cols = np.nonzero(region & (depth < near + margin))
        line = blade_centre_line(np.stack([cols, rows], axis=1) + 0.5, max(2.0, cfg.min_line_frac * w))
        if line is not None and math.hypot(line[2] - line[0], line[3] - line[1]) > best_len:
            best, best_len = line, math.hypot(line[2] - line[0], line[3] - line[1])
    return best


def blade_regions_from_mask(blade_ids: np.ndarray, width: int, height: int, dilate_px: int) -> list[np.ndarray]:
    """The pixels where each blade's silhouette may lie, from a blade-index image (any resolution;
    -1: no blade, k: blade k): each blade's mask scaled to ``width`` x ``height`` (nearest neighbour)
    and dilated by ``dilate_px`` (the edge of a blurred layer lies up to a few pixels outside it)."""
    ids = np.asarray(blade_ids)
    regions = []
    for k in np.unique(ids[ids >= 0]):
        m = (ids == k).astype(np.uint8)
        if m.shape != (height, width):
            m = cv2.resize(m, (width, height), interpolation=cv2.INTER_NEAREST)
        if dilate_px > 0:
            size = 2 * int(dilate_px) + 1
            m = cv2.dilate(m, np.ones((size, size), np.uint8))
        regions.append(m.astype(bool))
    return regions


def blade_regions_from_boxes(
    blade_boxes: np.ndarray, tower_boxes: np.ndarray, width: int, height: int, pad_px: int
) -> list[np.ndarray]:
    """The pixels where each blade's silhouette may lie, from detector boxes: each blade box (grown
    by ``pad_px``) minus every tower box (a blade in front of the tower is not searched there: the
    tower's straight edges would compete with it)."""
    towers = np.zeros((height, width), dtype=bool)
    for x0, y0, x1, y1 in np.asarray(tower_boxes, dtype=np.float64).reshape(-1, 4):
        c0, r0 = max(0, int(math.floor(x0))), max(0, int(math.floor(y0)))
        c1, r1 = min(width, int(math.ceil(x1))), min(height, int(math.ceil(y1)))
        towers[r0:r1, c0:c1] = True
    regions = []
    for x0, y0, x1, y1 in np.asarray(blade_boxes, dtype=np.float64).reshape(-1, 4):
        region = np.zeros((height, width), dtype=bool)
        c0, r0 = max(0, int(math.floor(x0)) - pad_px), max(0, int(math.floor(y0)) - pad_px)
        c1, r1 = min(width, int(math.ceil(x1)) + pad_px), min(height, int(math.ceil(y1)) + pad_px)
        region[r0:r1, c0:c1] = True
        region &= ~towers
        if region.any():
            regions.append(region)
    return regions
