"""YOLOv5 ``val.py``'s rectangular batches: :func:`rect_batch_shapes` and :func:`predict_rect`.

Images are sorted by aspect ratio (height / width) into batches; each batch gets one letterbox
shape, ``ceil(imgsz · ratio / stride + 0.5) · stride`` per side, so a batch of wide images is
padded far less than a square. Each image is read in RGB, its long side resized to ``imgsz``
(:func:`~wtkit.detect.boxes.resize_long_side`, area interpolation when shrinking) and letterboxed
into its batch's shape without enlarging. ``wtkit eval --map --weights`` and the training
validation (:mod:`wtkit.training.validate`, whose dataset loads its images with the same calls)
score what this preprocessing gives; ``wtkit detect`` pads to the smallest multiple of 32 instead.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch

from wtkit.detect.boxes import LetterboxInfo, letterbox, resize_long_side, scale_boxes
from wtkit.errors import DataError
from wtkit.imagefile import check_image_complete


def rect_batch_shapes(
    sizes: Sequence[tuple[int, int]], batch_size: int, imgsz: int, stride: int, pad: float = 0.5
) -> tuple[np.ndarray, np.ndarray]:
    """Order images by aspect ratio and give each batch one (height, width) shape.

    Args:
        sizes: (width, height) per image.

    Returns:
        ``(order, shapes)``: the image order [n] and per image (in that order) the [n, 2]
        (height, width) letterbox shape, a multiple of ``stride``.
    """
    wh = np.asarray(sizes, np.float64)
    ar = wh[:, 1] / wh[:, 0]
    order = ar.argsort(kind="stable")
    ar = ar[order]
    n = len(order)
    shapes = np.zeros((n, 2), np.int64)
    for start in range(0, n, batch_size):
        a = ar[start : start + batch_size]
        hw = [1.0, 1.0]
        if a.max() < 1:
            hw = [a.max(), 1.0]
        elif a.min() > 1:
            hw = [1.0, 1.0 / a.min()]
        shapes[start : start + batch_size] = np.ceil(np.array(hw) * imgsz / stride + pad).astype(np.int64) * stride
    return order, shapes


def read_rgb_long_side(path: str | os.PathLike, imgsz: int, augment: bool = False) -> np.ndarray:
    """An image file in RGB (EXIF orientation applied, as ``cv2.imread`` does) with its long side ``imgsz``.

    Raises:
        DataError: the file cannot be decoded.
    """
    import cv2

    im = cv2.imread(os.fspath(path), cv2.IMREAD_COLOR)
    if im is None:
        raise DataError(f"{path}: not a readable image")
    return resize_long_side(cv2.cvtColor(im, cv2.COLOR_BGR2RGB), imgsz, augment)


def letterbox_rect(
    image: np.ndarray, shape: tuple[int, int], original: tuple[int, int], scaleup: bool = False
) -> tuple[np.ndarray, LetterboxInfo]:
    """Letterbox an image (already resized, see :func:`read_rgb_long_side`) to exactly ``shape`` (h, w).

    Args:
        image: HWC image.
        shape: the batch's (height, width).
        original: (width, height) of the image file, which the returned info maps back to.
        scaleup: allow enlarging (training samples) or only shrink (validation).

    Returns:
        The padded image and a :class:`~wtkit.detect.boxes.LetterboxInfo` from the original
        image to it (``letterboxed = original · ratio + pad``).
    """
    th, tw = int(shape[0]), int(shape[1])
    out, info = letterbox(image, (th, tw), auto=False, scaleup=scaleup, target=(th, tw))
    ow, oh = original
    return out, LetterboxInfo(shape=(int(oh), int(ow)), new_shape=info.new_shape, resized=info.resized, pad=info.pad)


def to_chw_tensor(image: np.ndarray) -> torch.Tensor:
    """HWC uint8 image → contiguous CHW tensor (what the detector's batches stack)."""
    return torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1)))


def predict_rect(
    detector,
    paths: Sequence[str | os.PathLike],
    sizes: Sequence[tuple[int, int]],
    batch: int,
    progress: Callable[[int, int], None] | None = None,
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Run a :class:`~wtkit.detect.Detector` over image files with ``val.py``'s rect batches.

    The detector's model, device, precision and NMS settings apply; its ``imgsz`` and ``stride``
    set the batch shapes. Every file is checked for truncation before the first forward pass;
    one batch of images is in memory at a time.

    Args:
        detector: a Detector (``predict_tensor``, ``imgsz``, ``stride``).
        paths: image files.
        sizes: (width, height) of each image in pixels.
        batch: images per forward pass (and per rect shape).
        progress: ``progress(done, total)`` images after each batch.

    Returns:
        Per image of ``paths`` (same order): xyxy [n, 4] float64 in original-image pixels
        (clipped), conf [n] float64, cls [n] int64.

    Raises:
        DataError: an image is truncated or cannot be read (naming the file).
    """

    paths = [Path(p) for p in paths]
    for p in paths:
        check_image_complete(p)
    n = len(paths)
    if n == 0:
        return []
    sizes = [(int(w), int(h)) for w, h in sizes]
    stride = int(getattr(detector, "stride", 32))  # the Detector's letterbox stride (32, or an ONNX export's)
    order, shapes = rect_batch_shapes(sizes, batch, detector.imgsz, stride)
    out: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = [
        (np.zeros((0, 4)), np.zeros(0), np.zeros(0, np.int64))
    ] * n
    for start in range(0, n, batch):
        rows = range(start, min(start + batch, n))
        images, infos = [], []
        for k in rows:
            i = int(order[k])
            image = read_rgb_long_side(paths[i], detector.imgsz)
            boxed, info = letterbox_rect(image, tuple(shapes[k]), sizes[i])
            images.append(to_chw_tensor(boxed))
            infos.append(info)
        for k, det, info in zip(rows, detector.predict_tensor(torch.stack(images, 0)), infos, strict=True):
            xyxy = scale_boxes(det[:, :4].double().cpu().numpy(), info)
            out[int(order[k])] = (xyxy, det[:, 4].double().numpy(), det[:, 5].long().numpy())
        if progress is not None:
            progress(rows.stop, n)
    return out
