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
   on it and ``cv2.HoughLinesP`` fits segments; a segment is kept when the depth layer changes
   across it (a silhouette edge of the near structure, not texture), optionally when it is not
   near-vertical (``reject_vertical_deg``, the authors' tower filter); the longest is returned.
   A blade's leading edge is its straight silhouette edge (the trailing edge bends with the
   chord), so the longest straight silhouette segment lies on a leading edge. The edge is only
   sought within ``max_distance_m`` of the rotor (farther, it carries no reward).

Images are (H, W) or (H, W, 3) arrays; pixels have the origin at the top-left, x right, y down;
a box or a line is four floats in pixels of the RGB image; depths are planar metres, inf = sky.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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


def _layer_at(layer: np.ndarray, x: float, y: float) -> int:
    """Layer value (0/1) at a point, -1 outside the image."""
    h, w = layer.shape
    xi, yi = int(round(x)), int(round(y))
    if 0 <= xi < w and 0 <= yi < h:
        return int(layer[yi, xi])
    return -1


def _is_silhouette(layer: np.ndarray, line: np.ndarray, probe: float) -> bool:
    """The near layer is on one side of the segment and not on the other (checked at 3 points)."""
    x1, y1, x2, y2 = (float(v) for v in line)
    length = math.hypot(x2 - x1, y2 - y1)
    nx, ny = -(y2 - y1) / length, (x2 - x1) / length
    votes = 0
    for t in (0.25, 0.5, 0.75):
        px, py = x1 + t * (x2 - x1), y1 + t * (y2 - y1)
        a = _layer_at(layer, px + probe * nx, py + probe * ny)
        b = _layer_at(layer, px - probe * nx, py - probe * ny)
        votes += int(a >= 0 and b >= 0 and a != b)
    return votes >= 2


def detect_leading_edge(depth: np.ndarray, closest_m: float | None, cfg: EdgeConfig, far_m: float) -> Line | None:
    """Longest silhouette line of the near depth layer (the paper's edge detection, step 5).

    Args:
        depth: (H, W) finite depth in metres at the RGB resolution (after upsampling).
        closest_m: closest rotor distance (from the box crop); None uses the image minimum.
        cfg: blur, Canny and Hough parameters.
        far_m: the value that stands for sky.

    Returns:
        (x1, y1, x2, y2) in pixels, or None when no line passes the filters.
    """
    h, w = depth.shape
    near = float(depth.min()) if closest_m is None else float(closest_m)
    if near >= far_m:
        return None
    margin = max(cfg.layer_margin_m, cfg.layer_margin_frac * near)
    layer = (depth < near + margin).astype(np.uint8)
    image = layer * np.uint8(255)
    if cfg.blur_ksize > 1:
        image = cv2.GaussianBlur(image, (cfg.blur_ksize, cfg.blur_ksize), 0)
    edges = cv2.Canny(image, cfg.canny_low, cfg.canny_high)
    lines = cv2.HoughLinesP(
        edges,
        rho=1,
        theta=math.pi / 180.0,
        threshold=cfg.hough_threshold,
        minLineLength=max(2.0, cfg.min_line_frac * w),
        maxLineGap=max(1.0, cfg.max_gap_frac * w),
    )
    if lines is None:
        return None
    best: np.ndarray | None = None
    best_len = 0.0
    sin_reject = math.sin(math.radians(cfg.reject_vertical_deg))
    for line in np.asarray(lines).reshape(-1, 4):
        x1, y1, x2, y2 = (float(v) for v in line)
        length = math.hypot(x2 - x1, y2 - y1)
        if length <= best_len or (sin_reject > 0 and abs(x2 - x1) <= length * sin_reject):
            continue
        if not _is_silhouette(layer, line, cfg.side_probe_px):
            continue
        best, best_len = line, length
    if best is None:
        return None
    x1, y1, x2, y2 = (float(v) for v in best)
    if (x1, y1) > (x2, y2):  # a canonical order: left end first
        x1, y1, x2, y2 = x2, y2, x1, y1
    return (x1, y1, x2, y2)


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
) -> Percept:
    """Steps 4-5 given the box of step 3: distance in the box and the leading edge.

    Args:
        box: rotor box in RGB pixels or None.
        confidence: its confidence.
        depth_lowres: the depth camera image (h, w) in metres (inf = sky).
        width, height: RGB image size the depth is upsampled to.
        cfg: edge detection parameters.
        far_m: depth standing for sky / the clipping distance.
    """
    depth = upsample_depth(depth_lowres, width, height, far_m)
    if box is None:
        return Percept(False, 0.0, None, None, None, width, height)
    closest = closest_in_box(depth, box, far_m)
    near_enough = closest is not None and (cfg.max_distance_m <= 0 or closest <= cfg.max_distance_m)
    edge = detect_leading_edge(depth, closest, cfg, far_m) if near_enough else None
    return Percept(True, float(confidence), box, closest, edge, width, height)
