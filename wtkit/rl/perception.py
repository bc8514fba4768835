"""Perception of the inspection drone, following the paper's five steps (section III-C).

1. kinematics (position, velocity, attitude) come from the drone's own state estimate
   (:mod:`wtkit.sim.drone`);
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
   upwind; :func:`~wtkit.rl.leading_edge.edge_kind`); the hub is the hub's pixels in the mask (``oracle``) or where the
   blade boxes meet (``yolo``). The longest kept segment is returned. The tower, the nacelle and
   other turbines never supply it, nor a trailing edge. The edge is only sought within
   ``max_distance_m`` of the rotor (farther, it carries no reward). ``blade_only: false`` and
   ``leading_only: false`` restore the earlier search (any near-layer silhouette).

This module holds the percept, the depth steps (4) and :func:`perceive`; the leading-edge search
(5) and the blade pixels are :mod:`wtkit.rl.leading_edge`, the rotor box of a detector's output
(3, followed from frame to frame) :mod:`wtkit.rl.tracker`, and the environment's use of the
simulator's sensors :mod:`wtkit.rl.sensing`.

Images are (H, W) or (H, W, 3) arrays; pixels have the origin at the top-left, x right, y down;
a box or a line is four floats in pixels of the RGB image; depths are planar metres, inf = sky.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from wtkit.rl.config import EdgeConfig
from wtkit.rl.leading_edge import Line, detect_leading_edge
from wtkit.rl.tracker import Box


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
