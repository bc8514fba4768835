"""Image and box augmentation for detector training: mosaic, random affine, HSV, flips, mixup
and an albumentations pipeline (letterbox and the box formats: :mod:`wtkit.detect.boxes`).

Every random function takes a ``numpy.random.Generator`` so a sample's augmentation depends only
on its own seed. Images are HWC uint8 RGB; boxes are ``[n, 4]`` pixel ``x1, y1, x2, y2`` in the
image they travel with, class ids a separate ``[n]`` array. Padding is grey
:data:`~wtkit.detect.boxes.PAD_VALUE` (114).
"""

from __future__ import annotations

import logging
import math
import warnings

import cv2
import numpy as np

from wtkit.detect.boxes import PAD_VALUE, xywhn_to_xyxy, xyxy_to_xywhn
from wtkit.training.hyp import Hyp

logger = logging.getLogger(__name__)


def box_candidates(
    before: np.ndarray, after: np.ndarray, wh_thr: float = 2, ar_thr: float = 100, area_thr: float = 0.1
) -> np.ndarray:
    """Boxes worth keeping after a warp: wider and taller than ``wh_thr`` px, at least ``area_thr``
    of their (scaled) original area and with an aspect ratio below ``ar_thr``.

    Args:
        before: [n, 4] xyxy before the warp, already multiplied by the warp's scale.
        after: [n, 4] xyxy after the warp (clipped).

    Returns:
        [n] bool mask.
    """
    w1, h1 = before[:, 2] - before[:, 0], before[:, 3] - before[:, 1]
    w2, h2 = after[:, 2] - after[:, 0], after[:, 3] - after[:, 1]
    ar = np.maximum(w2 / (h2 + 1e-16), h2 / (w2 + 1e-16))
    return (w2 > wh_thr) & (h2 > wh_thr) & (w2 * h2 / (w1 * h1 + 1e-16) > area_thr) & (ar < ar_thr)


def random_perspective(
    image: np.ndarray,
    boxes: np.ndarray,
    classes: np.ndarray,
    hyp: Hyp,
    rng: np.random.Generator,
    border: tuple[int, int] = (0, 0),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random rotation, scale, shear, perspective and translation of an image and its boxes.

    The output is the input size plus ``2·border`` (height, width); a negative border crops, as
    mosaic does to bring its 2s canvas back to s. Boxes are warped by their 4 corners, clipped and
    filtered with :func:`box_candidates`.
    """
    height = image.shape[0] + border[0] * 2
    width = image.shape[1] + border[1] * 2
    centre = np.eye(3)
    centre[0, 2] = -image.shape[1] / 2
    centre[1, 2] = -image.shape[0] / 2
    persp = np.eye(3)
    persp[2, 0] = rng.uniform(-hyp.perspective, hyp.perspective)
    persp[2, 1] = rng.uniform(-hyp.perspective, hyp.perspective)
    rot = np.eye(3)
    angle = rng.uniform(-hyp.degrees, hyp.degrees)
    scale = rng.uniform(1 - hyp.scale, 1 + hyp.scale)
    rot[:2] = cv2.getRotationMatrix2D(angle=angle, center=(0, 0), scale=scale)
    shear = np.eye(3)
    shear[0, 1] = math.tan(rng.uniform(-hyp.shear, hyp.shear) * math.pi / 180)
    shear[1, 0] = math.tan(rng.uniform(-hyp.shear, hyp.shear) * math.pi / 180)
    trans = np.eye(3)
    trans[0, 2] = rng.uniform(0.5 - hyp.translate, 0.5 + hyp.translate) * width
    trans[1, 2] = rng.uniform(0.5 - hyp.translate, 0.5 + hyp.translate) * height
    m = trans @ shear @ rot @ persp @ centre
    if border != (0, 0) or not np.array_equal(m, np.eye(3)):
        fill = (PAD_VALUE,) * 3
        if hyp.perspective:
            image = cv2.warpPerspective(image, m, dsize=(width, height), borderValue=fill)
        else:
            image = cv2.warpAffine(image, m[:2], dsize=(width, height), borderValue=fill)
    n = len(boxes)
    if n:
        corners = np.ones((n * 4, 3))
        corners[:, :2] = boxes[:, [0, 1, 2, 3, 0, 3, 2, 1]].reshape(n * 4, 2)
        corners = corners @ m.T
        xy = corners[:, :2] / corners[:, 2:3] if hyp.perspective else corners[:, :2]
        xy = xy.reshape(n, 8)
        xs, ys = xy[:, [0, 2, 4, 6]], xy[:, [1, 3, 5, 7]]
        new = np.stack([xs.min(1), ys.min(1), xs.max(1), ys.max(1)], 1)
        new[:, [0, 2]] = new[:, [0, 2]].clip(0, width)
        new[:, [1, 3]] = new[:, [1, 3]].clip(0, height)
        keep = box_candidates(boxes * scale, new, area_thr=0.10)
        boxes, classes = new[keep].astype(np.float32), classes[keep]
    return image, boxes, classes


def augment_hsv(image: np.ndarray, hyp: Hyp, rng: np.random.Generator) -> np.ndarray:
    """Random hue, saturation and value gains (``1 + U(-1, 1)·gain``) on an RGB image, via lookup tables."""
    if not (hyp.hsv_h or hyp.hsv_s or hyp.hsv_v):
        return image
    gains = rng.uniform(-1, 1, 3) * np.array([hyp.hsv_h, hyp.hsv_s, hyp.hsv_v]) + 1
    hue, sat, val = cv2.split(cv2.cvtColor(image, cv2.COLOR_RGB2HSV))
    x = np.arange(0, 256, dtype=np.float64)
    lut_h = ((x * gains[0]) % 180).astype(np.uint8)
    lut_s = np.clip(x * gains[1], 0, 255).astype(np.uint8)
    lut_v = np.clip(x * gains[2], 0, 255).astype(np.uint8)
    hsv = cv2.merge((cv2.LUT(hue, lut_h), cv2.LUT(sat, lut_s), cv2.LUT(val, lut_v)))
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)


def flip(
    image: np.ndarray, boxes: np.ndarray, hyp: Hyp, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Random vertical (``flipud``) and horizontal (``fliplr``) flips of an image and its xyxy boxes."""
    h, w = image.shape[:2]
    if rng.random() < hyp.flipud:
        image = np.ascontiguousarray(image[::-1])
        boxes = boxes.copy()
        boxes[:, [1, 3]] = h - boxes[:, [3, 1]]
    if rng.random() < hyp.fliplr:
        image = np.ascontiguousarray(image[:, ::-1])
        boxes = boxes.copy()
        boxes[:, [0, 2]] = w - boxes[:, [2, 0]]
    return image, boxes


def mosaic_canvas(
    images: list[np.ndarray], boxes: list[np.ndarray], size: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Tile 4 images (long side already ``size``) around a random centre of a 2s×2s canvas.

    Args:
        images: 4 HWC images; the first is the sample itself.
        boxes: per image, [n, 4] xyxy pixels in that image.
        size: s, the training image size.

    Returns:
        The canvas (2s×2s, padded with :data:`PAD_VALUE`) and the boxes [N, 4] in canvas pixels,
        clipped to it (not yet filtered).
    """
    s = size
    yc, xc = (int(rng.uniform(s / 2, 3 * s / 2)) for _ in range(2))
    canvas = np.full((2 * s, 2 * s, images[0].shape[2]), PAD_VALUE, dtype=np.uint8)
    out = []
    for i, (img, b) in enumerate(zip(images, boxes, strict=True)):
        h, w = img.shape[:2]
        if i == 0:  # top left
            x1a, y1a, x2a, y2a = max(xc - w, 0), max(yc - h, 0), xc, yc
            x1b, y1b, x2b, y2b = w - (x2a - x1a), h - (y2a - y1a), w, h
        elif i == 1:  # top right
            x1a, y1a, x2a, y2a = xc, max(yc - h, 0), min(xc + w, 2 * s), yc
            x1b, y1b, x2b, y2b = 0, h - (y2a - y1a), min(w, x2a - x1a), h
        elif i == 2:  # bottom left
            x1a, y1a, x2a, y2a = max(xc - w, 0), yc, xc, min(2 * s, yc + h)
            x1b, y1b, x2b, y2b = w - (x2a - x1a), 0, w, min(y2a - y1a, h)
        else:  # bottom right
            x1a, y1a, x2a, y2a = xc, yc, min(xc + w, 2 * s), min(2 * s, yc + h)
            x1b, y1b, x2b, y2b = 0, 0, min(w, x2a - x1a), min(y2a - y1a, h)
        canvas[y1a:y2a, x1a:x2a] = img[y1b:y2b, x1b:x2b]
        shifted = b.copy()
        shifted[:, [0, 2]] += x1a - x1b
        shifted[:, [1, 3]] += y1a - y1b
        out.append(shifted)
    all_boxes = np.concatenate(out, 0) if out else np.zeros((0, 4), np.float32)
    np.clip(all_boxes, 0, 2 * s, out=all_boxes)
    return canvas, all_boxes.astype(np.float32)


def mixup(
    a: tuple[np.ndarray, np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray, np.ndarray],
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Blend two (image, boxes, classes) samples of equal size with a Beta(32, 32) ratio; boxes of both kept."""
    r = rng.beta(32.0, 32.0)
    image = (a[0].astype(np.float32) * r + b[0].astype(np.float32) * (1 - r)).astype(np.uint8)
    return image, np.concatenate([a[1], b[1]], 0), np.concatenate([a[2], b[2]], 0)


class Albumentations:
    """Pixel-level albumentations (blur, median blur, grey, CLAHE) that keep the boxes valid.

    Built for albumentations 2.x: a ``Compose`` with ``yolo``-format box parameters that clip and
    filter invalid boxes, seeded per call from the sample's generator so the result is
    reproducible and independent of worker processes. Inactive when all probabilities are 0.
    """

    def __init__(self, hyp: Hyp) -> None:
        self.transform = None
        probs = {"blur": hyp.blur, "median_blur": hyp.median_blur, "to_gray": hyp.to_gray, "clahe": hyp.clahe}
        if not any(probs.values()):
            return
        import albumentations as A  # noqa: N812  (the package's documented alias)

        with warnings.catch_warnings():  # all-pixel pipelines warn that no transform moves the boxes
            warnings.simplefilter("ignore", UserWarning)
            self.transform = self._compose(A, hyp)
        logger.debug("albumentations: %s", probs)

    @staticmethod
    def _compose(A, hyp: Hyp):  # noqa: N803
        return A.Compose(
            [
                A.Blur(blur_limit=(3, 7), p=hyp.blur),
                A.MedianBlur(blur_limit=(3, 7), p=hyp.median_blur),
                A.ToGray(num_output_channels=3, p=hyp.to_gray),
                A.CLAHE(clip_limit=(1, 4), tile_grid_size=(8, 8), p=hyp.clahe),
            ],
            bbox_params=A.BboxParams(format="yolo", label_fields=["class_labels"], clip=True,
                                     filter_invalid_bboxes=True),
        )

    @property
    def active(self) -> bool:
        """Whether any transform can fire."""
        return self.transform is not None

    def __call__(
        self, image: np.ndarray, boxes: np.ndarray, classes: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Apply to an RGB image with xyxy pixel boxes; returns the new image, boxes and classes."""
        if self.transform is None:
            return image, boxes, classes
        h, w = image.shape[:2]
        keep = ((boxes[:, 2] - boxes[:, 0]) > 0) & ((boxes[:, 3] - boxes[:, 1]) > 0)
        boxes, classes = boxes[keep], classes[keep]
        self.transform.set_random_seed(int(rng.integers(2**31 - 1)))
        out = self.transform(image=image, bboxes=xyxy_to_xywhn(boxes, w, h), class_labels=classes.tolist())
        new_boxes = np.asarray(out["bboxes"], np.float32).reshape(-1, 4)
        return (
            out["image"],
            xywhn_to_xyxy(new_boxes, w, h),
            np.asarray(out["class_labels"], np.float32).reshape(-1),
        )
