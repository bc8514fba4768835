"""Perception of the inspection drone, following the paper's five steps (section III-C).

1. kinematics (position, velocity, attitude) come from the drone's own state estimate
   (:mod:`wtkit.rl.drone`);
2. the camera is re-aligned with the body: the environment renders from the drone's position
   along its heading (a levelled gimbal, as the authors reset the camera to position and yaw);
3. the rotor box (x_min, y_min, x_max, y_max), a detected flag and a confidence come from the
   Detector on the RGB image (``perception="yolo"``) or from the segmentation mask of the
   rotor (``perception="oracle"``, confidence 1);
4. the depth image of the lower-resolution depth camera is bilinearly upsampled to the RGB size,
   cropped to the box, and its closest point is the distance to the rotor in metres;
5. the leading edge: the near depth layer (pixels closer than the closest point plus
   max(``layer_margin_m``, ``layer_margin_frac`` x closest)) is blurred, Canny edges are found
   on it, edge pixels outside the **blade pixels** are dropped (``oracle``: the main turbine's
   blades in the segmentation mask; ``yolo``: the detector's blade boxes that lie inside the
   tracked rotor's box, minus every tower box), and ``cv2.HoughLinesP`` fits segments. A segment
   is kept when the depth layer changes across it (a silhouette edge, not texture) and it is a
   **leading** edge: along the span (within ``radial_tol_deg`` of the direction from the hub)
   with the blade material behind it with respect to the rotor's motion (clockwise seen from
   upwind; :func:`edge_kind`); the hub is the hub's pixels in the mask (``oracle``) or where the
   blade boxes meet (``yolo``). The longest kept segment is returned. The tower, the nacelle and
   other turbines never supply it, nor a trailing edge. The edge is only sought within
   ``max_distance_m`` of the rotor (farther, it carries no reward). ``blade_only: false`` and
   ``leading_only: false`` restore the earlier search (any near-layer silhouette).

Images are (H, W) or (H, W, 3) arrays; pixels have the origin at the top-left, x right, y down;
a box or a line is four floats in pixels of the RGB image; depths are planar metres, inf = sky.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from wtkit.detect.boxes import box_iou
from wtkit.rl.config import EdgeConfig

Box = tuple[float, float, float, float]
Line = tuple[float, float, float, float]


@dataclass(frozen=True)
class Percept:
    """What the perception extracted from one camera frame.

    Attributes:
        detected: a rotor box was found.
        confidence: detector confidence of that box (1.0 for the oracle, 0.0 when not detected).
        box: (x_min, y_min, x_max, y_max) pixels of the RGB image, or None.
        closest_m: closest depth inside the box in metres, or None (no box, or only sky in it).
        edge: leading-edge segment (x1, y1, x2, y2) pixels, or None.
        width, height: RGB image size in pixels.
    """

    detected: bool
    confidence: float
    box: Box | None
    closest_m: float | None
    edge: Line | None
    width: int
    height: int


def finite_depth(depth: np.ndarray, far_m: float) -> np.ndarray:
    """Depth as float32 with inf/NaN (sky) replaced by ``far_m`` and everything clipped to it."""
    d = np.asarray(depth, dtype=np.float32)
    d = np.where(np.isfinite(d), d, np.float32(far_m))
    return np.minimum(d, np.float32(far_m))


def downsample_depth(depth: np.ndarray, width: int, height: int, far_m: float) -> np.ndarray:
    """Emulate a lower-resolution depth camera: area-average the (finite) depth to ``width`` x ``height``."""
    d = finite_depth(depth, far_m)
    if d.shape == (height, width):
        return d
    return cv2.resize(d, (width, height), interpolation=cv2.INTER_AREA)


def upsample_depth(depth: np.ndarray, width: int, height: int, far_m: float) -> np.ndarray:
    """Bilinearly upsample a depth image (metres) to ``width`` x ``height`` (the paper's step 4)."""
    d = finite_depth(depth, far_m)
    if d.shape == (height, width):
        return d
    return cv2.resize(d, (width, height), interpolation=cv2.INTER_LINEAR)


def mask_box(mask: np.ndarray, scale_x: float = 1.0, scale_y: float = 1.0) -> Box | None:
    """Bounding box (x_min, y_min, x_max, y_max) of a boolean mask, in pixel-edge coordinates.

    A single pixel (r, c) gives (c, r, c + 1, r + 1). ``scale_x``/``scale_y`` convert to another
    image size (e.g. from the depth camera's mask to RGB pixels). None for an empty mask.
    """
    cols = np.flatnonzero(mask.any(axis=0))
    if cols.size == 0:
        return None
    rows = np.flatnonzero(mask.any(axis=1))
    return (
        float(cols[0]) * scale_x,
        float(rows[0]) * scale_y,
        float(cols[-1] + 1) * scale_x,
        float(rows[-1] + 1) * scale_y,
    )


def closest_in_box(depth: np.ndarray, box: Box, far_m: float) -> float | None:
    """Closest depth (metres) inside ``box`` of a full-resolution depth image; None if only sky."""
    h, w = depth.shape
    x0, y0 = max(0, int(math.floor(box[0]))), max(0, int(math.floor(box[1])))
    x1, y1 = min(w, int(math.ceil(box[2]))), min(h, int(math.ceil(box[3])))
    if x1 <= x0 or y1 <= y0:
        return None
    value = float(depth[y0:y1, x0:x1].min())
    return None if value >= far_m else value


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


def rotor_blades(
    rotor_box: Box, xyxy: np.ndarray, conf: np.ndarray, cls: np.ndarray, blade_class: int, min_conf: float,
    min_overlap: float,
) -> np.ndarray:
    """Indices of the blade detections that belong to the tracked rotor.

    A blade box belongs to it when at least ``min_overlap`` of its area lies inside the rotor box
    (a blade's box is part of its rotor's box) and its confidence is >= ``min_conf``; the blades of
    other turbines lie outside the rotor box or behind the near layer.
    """
    xyxy = np.asarray(xyxy, dtype=np.float64).reshape(-1, 4)
    conf = np.asarray(conf, dtype=np.float64).reshape(-1)
    keep = np.flatnonzero((np.asarray(cls).astype(int).reshape(-1) == blade_class) & (conf >= min_conf))
    if keep.size == 0:
        return keep
    b = xyxy[keep]
    iw = np.clip(np.minimum(b[:, 2], rotor_box[2]) - np.maximum(b[:, 0], rotor_box[0]), 0, None)
    ih = np.clip(np.minimum(b[:, 3], rotor_box[3]) - np.maximum(b[:, 1], rotor_box[1]), 0, None)
    area = np.clip((b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1]), 1e-9, None)
    return keep[(iw * ih) / area >= min_overlap]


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


def hub_from_blade_boxes(blade_boxes: np.ndarray, rotor_box: Box) -> tuple[float, float]:
    """Where the hub is, from the blade boxes of a rotor: the blades meet at the hub, so it is the
    midpoint of the closest pair of corners of the two largest blade boxes; with fewer than two, the
    rotor box centre (right for a whole rotor in view; near the image centre for a close, clipped one).
    """
    boxes = np.asarray(blade_boxes, dtype=np.float64).reshape(-1, 4)
    if len(boxes) < 2:
        return (0.5 * (rotor_box[0] + rotor_box[2]), 0.5 * (rotor_box[1] + rotor_box[3]))
    area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    a, b = boxes[np.argsort(-area, kind="stable")[:2]]
    ca = np.array([[a[0], a[1]], [a[2], a[1]], [a[0], a[3]], [a[2], a[3]]])
    cb = np.array([[b[0], b[1]], [b[2], b[1]], [b[0], b[3]], [b[2], b[3]]])
    d = np.linalg.norm(ca[:, None, :] - cb[None, :, :], axis=-1)
    i, j = np.unravel_index(int(np.argmin(d)), d.shape)
    hub = 0.5 * (ca[i] + cb[j])
    return (float(hub[0]), float(hub[1]))


def detect_frames(detector: Any, images: list[np.ndarray], threads: int) -> list[Any]:
    """``detector.predict(images)`` (RGB) in one batched forward pass with ``threads`` torch threads
    (0: every core); the process's thread count is restored afterwards (switching measured free of
    cost on an idle machine)."""
    import torch

    k = threads or os.cpu_count() or 1
    before = torch.get_num_threads()
    if before != k:
        torch.set_num_threads(k)
    try:
        return list(detector.predict(list(images), channels="rgb"))
    finally:
        if before != k:
            torch.set_num_threads(before)


def best_rotor_detection(
    xyxy: np.ndarray, conf: np.ndarray, cls: np.ndarray, rotor_class: int = 0
) -> tuple[Box, float] | None:
    """The most confident rotor box of one image's detections, or None."""
    if len(xyxy) == 0:
        return None
    keep = np.flatnonzero(np.asarray(cls).astype(int) == rotor_class)
    if keep.size == 0:
        return None
    i = keep[int(np.argmax(np.asarray(conf)[keep]))]
    x0, y0, x1, y1 = (float(v) for v in xyxy[i])
    return (x0, y0, x1, y1), float(conf[i])


def shift_box(box: Box, dx: float, dy: float) -> Box:
    """``box`` moved by (dx, dy) pixels."""
    return (box[0] + dx, box[1] + dy, box[2] + dx, box[3] + dy)


class RotorTracker:
    """Keeps the perception on the turbine the episode started with.

    The detector sees every rotor in the frame, the inspected turbine's and those of the turbines
    behind it; picking the most confident box per frame makes the drone switch to a background
    turbine whenever that one scores higher for a frame (the oracle, reading the segmentation
    mask, never does). The tracker instead:

    - **acquires** the target as the most confident rotor box with confidence >= ``acquire_conf``
      (the start pose looks at the inspected turbine's hub);
    - **predicts** where the target's box moves from the drone's own ego-motion between frames
      (the heading change shifts the image by ``f tan(dyaw)`` pixels; a climb of dz metres at the
      box's last depth D shifts it down by ``f dz / D``), an estimate a real drone gets from its IMU
      and GPS;
    - **associates** the rotor box with the largest IoU with that prediction, accepting it when the
      IoU is >= ``min_iou`` and its confidence >= ``keep_conf`` (lower than ``acquire_conf``: a
      box that continues a track needs less evidence, as in ByteTrack's second association
      stage); any other rotor box is ignored, however confident;
    - reports a **miss** when nothing associates, and keeps predicting from the last box, so a
      target seen again after a short drop-out (``lost_after_steps`` > 1) is picked up where it
      should be.

    Args:
        acquire_conf: confidence needed to start a track.
        keep_conf: confidence needed to continue one (<= ``acquire_conf``).
        min_iou: minimum IoU between the predicted and the detected box.
        focal_px: focal length of the camera in pixels.
        rotor_class: class index of ``rotor`` in the detector's output.
    """

    def __init__(
        self, acquire_conf: float, keep_conf: float, min_iou: float, focal_px: float, rotor_class: int = 0
    ) -> None:
        self.acquire_conf = float(acquire_conf)
        self.keep_conf = float(keep_conf)
        self.min_iou = float(min_iou)
        self.focal_px = float(focal_px)
        self.rotor_class = int(rotor_class)
        self.reset()

    def reset(self) -> None:
        """Forget the target (a new episode or start pose)."""
        self.box: Box | None = None
        self.depth_m: float | None = None
        self.misses = 0

    def predicted(self, yaw_change_rad: float, climb_m: float) -> Box | None:
        """Where the target's last box is expected after the drone turned left by ``yaw_change_rad``
        and climbed ``climb_m`` (None without a track)."""
        if self.box is None:
            return None
        dx = self.focal_px * math.tan(yaw_change_rad)
        dy = self.focal_px * climb_m / self.depth_m if self.depth_m else 0.0
        return shift_box(self.box, dx, dy)

    def update(
        self, xyxy: np.ndarray, conf: np.ndarray, cls: np.ndarray, yaw_change_rad: float = 0.0, climb_m: float = 0.0
    ) -> tuple[Box, float] | None:
        """Associate one frame's detections with the target.

        Args:
            xyxy, conf, cls: the frame's detections (``[n, 4]`` pixels, ``[n]``, ``[n]``).
            yaw_change_rad: heading change since the previous frame (counter-clockwise, i.e. left, positive).
            climb_m: altitude change since the previous frame (up positive).

        Returns:
            (box, confidence) of the target, or None for a miss.
        """
        xyxy = np.asarray(xyxy, dtype=np.float64).reshape(-1, 4)
        conf = np.asarray(conf, dtype=np.float64).reshape(-1)
        cls = np.asarray(cls).astype(int).reshape(-1)
        rotor = np.flatnonzero(cls == self.rotor_class)
        prediction = self.predicted(yaw_change_rad, climb_m)
        found: tuple[Box, float] | None = None
        if prediction is None:  # acquisition: the per-frame rule, above acquire_conf
            strong = conf >= self.acquire_conf
            found = best_rotor_detection(xyxy[strong], conf[strong], cls[strong], self.rotor_class)
        else:
            candidates = rotor[conf[rotor] >= self.keep_conf]
            if candidates.size:
                iou = box_iou(np.asarray([prediction]), xyxy[candidates])[0]
                k = int(np.argmax(iou))
                if iou[k] >= self.min_iou:
                    i = candidates[k]
                    found = (tuple(float(v) for v in xyxy[i]), float(conf[i]))  # type: ignore[assignment]
        if found is None:
            self.misses += 1
            if prediction is not None:
                self.box = prediction
        else:
            self.misses = 0
            self.box = found[0]
        return found

    def set_depth(self, depth_m: float | None) -> None:
        """The closest depth in the target's box of this frame (used to predict vertical motion)."""
        if depth_m is not None:
            self.depth_m = float(depth_m)


def perceive(
    box: Box | None,
    confidence: float,
    depth_lowres: np.ndarray,
    width: int,
    height: int,
    cfg: EdgeConfig,
    far_m: float,
    regions: list[np.ndarray] | None = None,
    hub_xy: tuple[float, float] | None = None,
    feathered: bool = False,
) -> Percept:
    """Steps 4-5 given the box of step 3: distance in the box and the leading edge.

    Args:
        box: rotor box in RGB pixels or None.
        confidence: its confidence.
        depth_lowres: the depth camera image (h, w) in metres (inf = sky).
        width, height: RGB image size the depth is upsampled to.
        cfg: edge detection parameters.
        far_m: depth standing for sky / the clipping distance.
        regions, hub_xy, feathered: the blades' pixels, the hub and the rotor's state (see
            :func:`detect_leading_edge`).
    """
    depth = upsample_depth(depth_lowres, width, height, far_m)
    if box is None:
        return Percept(False, 0.0, None, None, None, width, height)
    closest = closest_in_box(depth, box, far_m)
    near_enough = closest is not None and (cfg.max_distance_m <= 0 or closest <= cfg.max_distance_m)
    edge = detect_leading_edge(depth, closest, cfg, far_m, regions, hub_xy, feathered) if near_enough else None
    return Percept(True, float(confidence), box, closest, edge, width, height)
