"""The detector's boxes of the episode's rotor: the target from frame to frame, its blades and its hub.

- :func:`best_rotor_detection`: the most confident rotor box of one frame;
- :class:`RotorTracker`: the target's box followed from frame to frame by the drone's ego-motion
  (``track_target``), so that background turbines are ignored;
- :func:`rotor_blades` and :func:`hub_from_blade_boxes`: the blade boxes that belong to the
  tracked rotor and where the hub is, for the leading-edge search (:mod:`wtkit.rl.leading_edge`).

Boxes are (x_min, y_min, x_max, y_max) floats in pixels of the RGB image.
"""

from __future__ import annotations

import math

import numpy as np

from wtkit.detect.boxes import box_iou

Box = tuple[float, float, float, float]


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
