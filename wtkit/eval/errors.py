"""Which mistakes of a detector to look at: the most confident false positives and the largest
misses of a labelled split.

Pure functions of a :class:`~wtkit.eval.inputs.GroundTruth` and its
:class:`~wtkit.eval.inputs.Predictions` (boxes xyxy in pixels of the original image). They
choose; :mod:`wtkit.viz.real` draws (``wtkit eval --map --error-figures``, docs/eval.md).

- A **false positive** is a prediction scoring at least ``conf`` that overlaps no label of any
  class (IoU < ``max_iou``, 0.1): background taken for a turbine, not a box of the wrong size or
  class. Per image, only the most confident one counts.
- A **miss** is a label that no prediction of its class scoring at least ``conf`` covers at IoU
  ``min_iou`` (0.5) or more.

The ``worst_*`` functions keep one per image (the most confident false positive, the largest
miss), worst first; ties keep image order.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from wtkit.detect.boxes import box_iou
from wtkit.eval.inputs import GroundTruth, Predictions

FIGURE_CONF = 0.25
"""Confidence from which a prediction counts (as in the confusion matrix and ``examples.png``)."""


@dataclass(frozen=True)
class FalsePositive:
    """A confident prediction where nothing is labelled.

    Attributes:
        image: index of the image in the ground truth (``gt.stems[image]``).
        box: ``(x1, y1, x2, y2)`` pixels.
        class_id: the predicted class.
        score: the prediction's confidence.
    """

    image: int
    box: tuple[float, float, float, float]
    class_id: int
    score: float


@dataclass(frozen=True)
class Miss:
    """A label no confident prediction of its class covers.

    Attributes:
        image: index of the image in the ground truth (``gt.stems[image]``).
        box: ``(x1, y1, x2, y2)`` pixels.
        class_id: the label's class.
        area: the box's area in pixels².
        best_iou: the best IoU of a prediction of the class (0 when there is none).
    """

    image: int
    box: tuple[float, float, float, float]
    class_id: int
    area: float
    best_iou: float


def _box(row: np.ndarray) -> tuple[float, float, float, float]:
    x1, y1, x2, y2 = (float(v) for v in row)
    return x1, y1, x2, y2


def _confident(preds: Predictions, i: int, conf: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    pb, ps, pc = preds.image(i)
    keep = ps >= conf
    return pb[keep], ps[keep], pc[keep]


def false_positives(
    gt: GroundTruth, preds: Predictions, conf: float = FIGURE_CONF, max_iou: float = 0.1
) -> list[FalsePositive]:
    """Per image (in image order), the most confident prediction scoring at least ``conf`` whose
    IoU with every label, of any class, is below ``max_iou``; images without one are left out."""
    out = []
    for i in range(len(gt)):
        gb, _ = gt.image(i)
        pb, ps, pc = _confident(preds, i, conf)
        if not len(pb):
            continue
        any_iou = box_iou(pb, gb).max(axis=1) if len(gb) else np.zeros(len(pb))
        bg = np.flatnonzero(any_iou < max_iou)
        if bg.size:
            k = bg[np.argmax(ps[bg])]
            out.append(FalsePositive(i, _box(pb[k]), int(pc[k]), float(ps[k])))
    return out


def misses(gt: GroundTruth, preds: Predictions, conf: float = FIGURE_CONF, min_iou: float = 0.5) -> list[Miss]:
    """Every label (in image, then label order) that no prediction of its class scoring at least
    ``conf`` overlaps at IoU ``min_iou`` or more."""
    out = []
    for i in range(len(gt)):
        gb, gc = gt.image(i)
        pb, _, pc = _confident(preds, i, conf)
        for j in range(len(gb)):
            same = pc == gc[j]
            best = float(box_iou(gb[j : j + 1], pb[same]).max()) if same.any() else 0.0
            if best < min_iou:
                w, h = gb[j, 2] - gb[j, 0], gb[j, 3] - gb[j, 1]
                out.append(Miss(i, _box(gb[j]), int(gc[j]), float(w * h), best))
    return out


T = TypeVar("T", FalsePositive, Miss)


def worst_per_image(items: Sequence[T], key: Callable[[T], float], count: int) -> list[T]:
    """The ``count`` items with the largest ``key``, at most one per image (its largest); ties
    keep the order of ``items``."""
    seen: set[int] = set()
    out = []
    for it in sorted(items, key=key, reverse=True):
        if it.image not in seen:
            seen.add(it.image)
            out.append(it)
    return out[:count]


def worst_false_positives(
    gt: GroundTruth, preds: Predictions, count: int = 6, conf: float = FIGURE_CONF
) -> list[FalsePositive]:
    """The ``count`` most confident :func:`false_positives`, one per image, most confident first."""
    return worst_per_image(false_positives(gt, preds, conf), key=lambda t: t.score, count=count)


def worst_misses(gt: GroundTruth, preds: Predictions, count: int = 6, conf: float = FIGURE_CONF) -> list[Miss]:
    """The ``count`` largest :func:`misses`, one per image, largest first."""
    return worst_per_image(misses(gt, preds, conf), key=lambda t: t.area, count=count)
