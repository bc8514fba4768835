"""Box formats, letterbox resizing and box IoU (pure functions): the one home of each.

Coordinates are pixels with the origin at the image's top-left corner; ``xyxy`` is
(x1, y1, x2, y2), ``xywh`` is (centre x, centre y, width, height). Image shapes are ``(h, w)``.
The YOLO label format is ``xywhn``: centre and size normalised by the image's width and height
(:func:`box_to_yolo` and :func:`yolo_to_box` for one box of Python floats, :func:`xywhn_to_xyxy`
and :func:`xyxy_to_xywhn` for ``[n, 4]`` arrays).

Only numpy is imported here; OpenCV when an image is resized and torch when a tensor is given,
so label writers (the dataset generator's worker processes) can use the box formats without them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

ArrayT = TypeVar("ArrayT")

PAD_VALUE = 114


def xywh2xyxy(boxes: ArrayT) -> ArrayT:
    """``[..., 4]`` centre/size boxes to corners (numpy array or torch tensor, same type out)."""
    half_wh = boxes[..., 2:4] / 2  # type: ignore[index]
    xy = boxes[..., 0:2]  # type: ignore[index]
    if isinstance(boxes, np.ndarray):
        return np.concatenate((xy - half_wh, xy + half_wh), -1)  # type: ignore[return-value]
    import torch

    return torch.cat((xy - half_wh, xy + half_wh), -1)  # type: ignore[return-value]


def xyxy2xywh(boxes: ArrayT) -> ArrayT:
    """``[..., 4]`` corner boxes to centre/size (numpy array or torch tensor, same type out)."""
    p1 = boxes[..., 0:2]  # type: ignore[index]
    p2 = boxes[..., 2:4]  # type: ignore[index]
    if isinstance(boxes, np.ndarray):
        return np.concatenate(((p1 + p2) / 2, p2 - p1), -1)  # type: ignore[return-value]
    import torch

    return torch.cat(((p1 + p2) / 2, p2 - p1), -1)  # type: ignore[return-value]


def xywhn_to_xyxy(xywhn: np.ndarray, w: float, h: float, padw: float = 0.0, padh: float = 0.0) -> np.ndarray:
    """Normalised ``cx, cy, w, h`` [n, 4] → float32 pixel ``x1, y1, x2, y2`` in a (w, h) image shifted by the pad."""
    out = np.empty_like(xywhn, dtype=np.float32)
    out[:, 0] = w * (xywhn[:, 0] - xywhn[:, 2] / 2) + padw
    out[:, 1] = h * (xywhn[:, 1] - xywhn[:, 3] / 2) + padh
    out[:, 2] = w * (xywhn[:, 0] + xywhn[:, 2] / 2) + padw
    out[:, 3] = h * (xywhn[:, 1] + xywhn[:, 3] / 2) + padh
    return out


def xyxy_to_xywhn(xyxy: np.ndarray, w: float, h: float) -> np.ndarray:
    """Pixel ``x1, y1, x2, y2`` [n, 4] → float32 normalised ``cx, cy, w, h`` in a (w, h) image (clipped to it)."""
    b = xyxy.astype(np.float32).copy()
    b[:, [0, 2]] = b[:, [0, 2]].clip(0, w)
    b[:, [1, 3]] = b[:, [1, 3]].clip(0, h)
    out = np.empty_like(b)
    out[:, 0] = (b[:, 0] + b[:, 2]) / 2 / w
    out[:, 1] = (b[:, 1] + b[:, 3]) / 2 / h
    out[:, 2] = (b[:, 2] - b[:, 0]) / w
    out[:, 3] = (b[:, 3] - b[:, 1]) / h
    return out


def box_to_yolo(box: Sequence[float], width: int, height: int) -> tuple[float, float, float, float]:
    """Pixel box ``(x1, y1, x2, y2)`` → normalised ``(cx, cy, w, h)`` for an image of ``width × height``."""
    x1, y1, x2, y2 = box
    return ((x1 + x2) / 2 / width, (y1 + y2) / 2 / height, (x2 - x1) / width, (y2 - y1) / height)


def yolo_to_box(cxcywh: Sequence[float], width: int, height: int) -> tuple[float, float, float, float]:
    """Normalised ``(cx, cy, w, h)`` → pixel box ``(x1, y1, x2, y2)`` (floats)."""
    cx, cy, w, h = cxcywh
    return ((cx - w / 2) * width, (cy - h / 2) * height, (cx + w / 2) * width, (cy + h / 2) * height)


@dataclass(frozen=True)
class LetterboxInfo:
    """How an image was letterboxed, to map boxes back to it.

    Attributes:
        shape: Original image ``(h, w)``.
        new_shape: Letterboxed (padded) image ``(h, w)``.
        resized: Size of the resized image content ``(h, w)`` before padding.
        pad: ``(left, top)`` padding in pixels.
    """

    shape: tuple[int, int]
    new_shape: tuple[int, int]
    resized: tuple[int, int]
    pad: tuple[int, int]

    @property
    def ratio(self) -> tuple[float, float]:
        """Scale ``(x, y)`` from original to letterboxed pixels."""
        return self.resized[1] / self.shape[1], self.resized[0] / self.shape[0]


def _as_hw(size: int | tuple[int, int]) -> tuple[int, int]:
    return (int(size), int(size)) if isinstance(size, int | np.integer) else (int(size[0]), int(size[1]))


def resized_shape(
    shape: tuple[int, int], imgsz: int | tuple[int, int], scaleup: bool = True
) -> tuple[int, int]:
    """``(h, w)`` of an image of ``shape`` scaled (aspect kept) to fit in ``imgsz``."""
    new_h, new_w = _as_hw(imgsz)
    h, w = shape
    r = min(new_h / h, new_w / w)
    if not scaleup:
        r = min(r, 1.0)
    return max(int(round(h * r)), 1), max(int(round(w * r)), 1)


def resize_long_side(image: np.ndarray, size: int, augment: bool) -> np.ndarray:
    """Resize so the longer side is ``size`` px, aspect kept (the image itself when it already is).

    Interpolation: bilinear when ``augment`` (training) or enlarging, area when shrinking (as
    YOLOv5's loader, whose validation images then go through :func:`letterbox` without enlarging).
    """
    import cv2

    h, w = image.shape[:2]
    r = size / max(h, w)
    if r == 1:
        return image
    interp = cv2.INTER_LINEAR if (augment or r > 1) else cv2.INTER_AREA
    return cv2.resize(image, (max(1, round(w * r)), max(1, round(h * r))), interpolation=interp)


def letterbox_target(
    shapes: list[tuple[int, int]], imgsz: int | tuple[int, int], stride: int = 32, auto: bool = True,
    scaleup: bool = True,
) -> tuple[int, int]:
    """Common padded ``(h, w)`` for a batch: the imgsz box, or (``auto``) the stride-aligned minimum."""
    if not auto:
        return _as_hw(imgsz)
    sizes = [resized_shape(s, imgsz, scaleup) for s in shapes]
    h = max(s[0] for s in sizes)
    w = max(s[1] for s in sizes)
    return int(math.ceil(h / stride) * stride), int(math.ceil(w / stride) * stride)


def letterbox(
    img: np.ndarray,
    imgsz: int | tuple[int, int] = 640,
    stride: int = 32,
    auto: bool = True,
    scaleup: bool = True,
    target: tuple[int, int] | None = None,
    pad_value: float = PAD_VALUE,
) -> tuple[np.ndarray, LetterboxInfo]:
    """Resize ``img`` (HxW or HxWxC) to fit ``imgsz`` keeping the aspect ratio, then pad.

    With ``auto`` the padding only reaches the next multiple of ``stride`` (the minimum rectangle);
    otherwise the result is ``imgsz``. ``target`` forces the padded ``(h, w)`` (used to batch images
    of different shapes). The content is centred; odd padding puts the extra pixel bottom/right.
    Resizing uses bilinear interpolation; padding uses ``pad_value`` (114, or 114/255 for float images).

    Returns:
        The letterboxed image and its :class:`LetterboxInfo`.
    """
    import cv2

    shape = (int(img.shape[0]), int(img.shape[1]))
    rh, rw = resized_shape(shape, imgsz, scaleup)
    if target is None:
        target = letterbox_target([shape], imgsz, stride, auto, scaleup)
    th, tw = target
    if th < rh or tw < rw:
        raise ValueError(f"letterbox target {target} is smaller than the resized image {(rh, rw)}")
    if (rh, rw) != shape:
        img = cv2.resize(img, (rw, rh), interpolation=cv2.INTER_LINEAR)
    dw, dh = (tw - rw) / 2, (th - rh) / 2
    top, bottom = int(round(dh - 0.1)), int(round(dh + 0.1))
    left, right = int(round(dw - 0.1)), int(round(dw + 0.1))
    if top or bottom or left or right:
        channels = 1 if img.ndim == 2 else img.shape[2]
        value = (pad_value,) * min(channels, 4) if channels > 1 else pad_value
        img = cv2.copyMakeBorder(img, top, bottom, left, right, cv2.BORDER_CONSTANT, value=value)
    return img, LetterboxInfo(shape=shape, new_shape=(th, tw), resized=(rh, rw), pad=(left, top))


def scale_boxes(boxes: ArrayT, info: LetterboxInfo, clip: bool = True) -> ArrayT:
    """Map ``[n, 4]`` xyxy boxes from letterboxed pixels back to the original image (exact inverse).

    Works on numpy arrays and torch tensors (a new array/tensor is returned); boxes are clipped to
    the image when ``clip``.
    """
    rx, ry = info.ratio
    left, top = info.pad
    out = boxes.clone() if hasattr(boxes, "clone") else np.array(boxes, copy=True)  # type: ignore[union-attr]
    out[..., [0, 2]] = (out[..., [0, 2]] - left) / rx  # type: ignore[index]
    out[..., [1, 3]] = (out[..., [1, 3]] - top) / ry  # type: ignore[index]
    if clip:
        h, w = info.shape
        out[..., [0, 2]] = out[..., [0, 2]].clip(0, w)  # type: ignore[index]
        out[..., [1, 3]] = out[..., [1, 3]].clip(0, h)  # type: ignore[index]
    return out  # type: ignore[return-value]


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU matrix ``[len(a), len(b)]`` of xyxy boxes (numpy)."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=2)
    area_a = np.prod(a[:, 2:] - a[:, :2], axis=1)
    area_b = np.prod(b[:, 2:] - b[:, :2], axis=1)
    union = area_a[:, None] + area_b[None, :] - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1), 0.0)
