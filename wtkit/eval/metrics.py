"""``evaluate(gt, preds, names)``: both protocols in one call, returning an :class:`EvalResult`.

This is the function the training loop calls every epoch: no printing, no files, no plots.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wtkit.eval.coco_protocol import CocoMetrics, coco_evaluate
from wtkit.eval.inputs import GroundTruth, Predictions
from wtkit.eval.yolo_protocol import YoloClassStats, ap_per_class, match_dataset


@dataclass(frozen=True)
class ClassMetrics:
    """YOLOv5-protocol numbers of one class (only classes with ground truth have them)."""

    precision: float
    recall: float
    map50: float
    map: float


@dataclass(frozen=True)
class YoloMetrics:
    """YOLOv5-protocol results (``val.py``'s matching and 101-point 'interp' AP).

    Attributes:
        precision, recall, f1: means over classes with ground truth, at ``best_conf``.
        map50, map: mean AP@.5 and AP@[.5:.95] over classes with ground truth.
        best_conf: the confidence that maximises the smoothed mean F1.
        per_class: class index → :class:`ClassMetrics`, for classes with ground truth.
        stats: the full per-class arrays and curves (for plots).
    """

    precision: float
    recall: float
    f1: float
    map50: float
    map: float
    best_conf: float
    per_class: dict[int, ClassMetrics]
    stats: YoloClassStats


@dataclass(frozen=True)
class EvalResult:
    """Detection metrics of one split under the COCO protocol and the YOLOv5 protocol.

    Attributes:
        names: class names (index = class id).
        images: number of images scored.
        instances: number of ground-truth boxes.
        images_per_class, instances_per_class: [nc] images containing / boxes of each class.
        predictions: number of detections scored.
        dropped: predictions whose image is not in the split (not scored).
        coco: COCOeval numbers (the headline).
        yolo: YOLOv5 ``val.py`` numbers.
    """

    names: tuple[str, ...]
    images: int
    instances: int
    images_per_class: tuple[int, ...]
    instances_per_class: tuple[int, ...]
    predictions: int
    dropped: int
    coco: CocoMetrics
    yolo: YoloMetrics

    @property
    def fitness(self) -> float:
        """Training fitness as YOLOv5 defines it: 0.1·mAP@.5 + 0.9·mAP@[.5:.95] (YOLOv5 protocol)."""
        return 0.1 * self.yolo.map50 + 0.9 * self.yolo.map

    def to_json(self) -> dict:
        """The report schema (``protocol``, ``images``, ``instances``, ``coco``, ``yolo``; extra keys allowed)."""
        c = self.coco
        coco_per_class = {
            name: {"map": c.per_class_map[k], "map50": c.per_class_map50[k]} for k, name in enumerate(self.names)
        }
        yolo_per_class = {
            self.names[k]: {"precision": m.precision, "recall": m.recall, "map50": m.map50, "map": m.map}
            for k, m in self.yolo.per_class.items()
        }
        return {
            "protocol": "coco+yolo",
            "images": self.images,
            "instances": self.instances,
            "predictions": self.predictions,
            "dropped_predictions": self.dropped,
            "names": list(self.names),
            "coco": {
                "map": c.map,
                "map50": c.map50,
                "map75": c.map75,
                "map_small": c.map_small,
                "map_medium": c.map_medium,
                "map_large": c.map_large,
                "ar1": c.ar1,
                "ar10": c.ar10,
                "ar100": c.ar100,
                "per_class": coco_per_class,
            },
            "yolo": {
                "precision": self.yolo.precision,
                "recall": self.yolo.recall,
                "f1": self.yolo.f1,
                "map50": self.yolo.map50,
                "map": self.yolo.map,
                "best_conf": self.yolo.best_conf,
                "fitness": self.fitness,
                "per_class": yolo_per_class,
            },
        }


def yolo_evaluate(gt: GroundTruth, preds: Predictions) -> YoloMetrics:
    """YOLOv5-protocol metrics (matching at IoU 0.50:0.95, 101-point interp AP, best-F1 P/R)."""
    tp = match_dataset(gt.image_index, gt.boxes, gt.classes, preds.image_index, preds.boxes, preds.classes)
    s = ap_per_class(tp, preds.conf, preds.classes, gt.classes)
    per_class = {
        int(c): ClassMetrics(
            precision=float(s.precision[i]),
            recall=float(s.recall[i]),
            map50=float(s.ap[i, 0]),
            map=float(s.ap[i].mean()),
        )
        for i, c in enumerate(s.classes)
    }
    k = len(s.classes)
    return YoloMetrics(
        precision=float(s.precision.mean()) if k else 0.0,
        recall=float(s.recall.mean()) if k else 0.0,
        f1=float(s.f1.mean()) if k else 0.0,
        map50=float(s.ap[:, 0].mean()) if k else 0.0,
        map=float(s.ap.mean()) if k else 0.0,
        best_conf=s.best_conf,
        per_class=per_class,
        stats=s,
    )


def evaluate(gt: GroundTruth, preds: Predictions, names: tuple[str, ...] | list[str]) -> EvalResult:
    """Score predictions against ground truth with the COCO and the YOLOv5 protocols.

    Args:
        gt: ground truth of the split (see :meth:`GroundTruth.from_dataset`).
        preds: predictions aligned with ``gt`` (see :meth:`Predictions.from_coco_json`).
        names: class names; class indices in ``gt`` and ``preds`` must be ``0..len(names)-1``.

    Returns:
        The :class:`EvalResult`; ``to_json()`` gives the report schema, ``fitness`` the training
        fitness.
    """
    names = tuple(names)
    if preds.num_images != len(gt):
        raise ValueError(f"predictions cover {preds.num_images} images, ground truth {len(gt)}")
    nc = len(names)
    instances_per_class = np.bincount(gt.classes, minlength=nc)[:nc]
    pairs = np.unique(gt.image_index * nc + gt.classes)
    images_per_class = np.bincount(pairs % nc, minlength=nc)[:nc]
    return EvalResult(
        names=names,
        images=len(gt),
        instances=gt.num_instances,
        images_per_class=tuple(int(v) for v in images_per_class),
        instances_per_class=tuple(int(v) for v in instances_per_class),
        predictions=preds.num_predictions,
        dropped=preds.dropped,
        coco=coco_evaluate(gt, preds, names),
        yolo=yolo_evaluate(gt, preds),
    )
