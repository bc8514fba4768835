"""The COCO protocol, computed by faster-coco-eval's ``COCOeval_faster`` (identical numbers to
pycocotools' ``COCOeval``).

Image ids are those of wtkit's COCO files and saved predictions: the file stem as an integer when
every stem of the split is a number (:func:`wtkit.data.coco.coco_image_ids`), else the index of
the sorted stems; so pycocotools on gen-data's ``instances_<split>.json`` and
``--save-predictions`` orders equal scores as here. Category ids are the class indices,
annotation ids start at 1. Ground-truth ``area`` (for small/medium/large) is the box area in
pixels² with width and height rounded to :data:`AREA_PRECISION_PX`, so an integer pixel box read
back from 6-decimal YOLO labels has its exact area (a 32x32 box: 1024, not 1024.006).
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass

import numpy as np

from wtkit.data.coco import coco_image_ids
from wtkit.eval.inputs import GroundTruth, Predictions
from wtkit.eval.json_files import gc_paused

AREA_PRECISION_PX = 0.01
"""Ground-truth box width and height are rounded to this many pixels before the COCO area. YOLO
labels with 6 decimals place a box edge within 5e-7 of the image size, so integer pixel sizes come
back exactly for images up to 10 000 px."""


@dataclass(frozen=True)
class CocoMetrics:
    """COCOeval results (bbox, maxDets 1/10/100, areas small < 32² <= medium < 96² <= large).

    A value of -1 is COCOeval's "no ground truth in this range" (e.g. ``map_small`` when there
    are no small objects).

    Attributes:
        map, map50, map75: AP@[.5:.95], AP@.5, AP@.75 (all areas, 100 detections).
        map_small, map_medium, map_large: AP@[.5:.95] by ground-truth area.
        ar1, ar10, ar100: AR@[.5:.95] with 1/10/100 detections per image.
        per_class_map, per_class_map50: per class index; None for a class without ground truth.
        summary: COCOeval's twelve summary lines.
    """

    map: float
    map50: float
    map75: float
    map_small: float
    map_medium: float
    map_large: float
    ar1: float
    ar10: float
    ar100: float
    per_class_map: tuple[float | None, ...]
    per_class_map50: tuple[float | None, ...]
    summary: tuple[str, ...]


def coco_datasets(gt: GroundTruth, preds: Predictions, names: tuple[str, ...]) -> tuple[dict, dict]:
    """The COCO ground-truth dataset dict and the detections dataset dict COCOeval consumes."""
    ids = image_id_array(gt)
    images = [
        {"id": i, "width": w, "height": h, "file_name": s}
        for i, s, (w, h) in zip(ids.tolist(), gt.stems, gt.sizes.tolist(), strict=True)
    ]
    categories = [{"id": c, "name": n} for c, n in enumerate(names)]
    gt_anns = _annotations(ids[gt.image_index], gt.boxes, gt.classes, None)
    dt_anns = _annotations(ids[preds.image_index], preds.boxes, preds.classes, preds.conf)
    return (
        {"images": images, "categories": categories, "annotations": gt_anns},
        {"images": images, "categories": categories, "annotations": dt_anns},
    )


def image_id_array(gt: GroundTruth) -> np.ndarray:
    """int64 [n_images]: the COCO image id of each image of ``gt`` (see the module docstring)."""
    ids = coco_image_ids(gt.stems)
    return np.asarray(ids if ids is not None else range(len(gt)), np.int64).reshape(len(gt))


def gt_area(boxes: np.ndarray) -> np.ndarray:
    """COCO ``area`` of ground-truth xyxy boxes [n, 4]: width · height, each rounded to 0.01 px."""
    per_px = round(1 / AREA_PRECISION_PX)
    wh = np.round((boxes[:, 2:] - boxes[:, :2]) * per_px) / per_px  # integers stay exact
    return wh[:, 0] * wh[:, 1]


def _annotations(img: np.ndarray, boxes: np.ndarray, classes: np.ndarray, scores: np.ndarray | None) -> list[dict]:
    """COCO annotation dicts (ids from 1, bbox xywh; area: :func:`gt_area` for ground truth, else w · h)."""
    xywh = np.concatenate([boxes[:, :2], boxes[:, 2:] - boxes[:, :2]], axis=1)
    area = (gt_area(boxes) if scores is None else xywh[:, 2] * xywh[:, 3]).tolist()
    cols = (img.tolist(), classes.tolist(), xywh.tolist(), area)
    if scores is None:
        return [
            {"id": k, "image_id": i, "category_id": c, "bbox": bb, "area": a, "iscrowd": 0}
            for k, (i, c, bb, a) in enumerate(zip(*cols, strict=True), 1)
        ]
    return [
        {"id": k, "image_id": i, "category_id": c, "bbox": bb, "area": a, "iscrowd": 0, "score": s}
        for k, (i, c, bb, a, s) in enumerate(zip(*cols, scores.tolist(), strict=True), 1)
    ]


def coco_evaluate(gt: GroundTruth, preds: Predictions, names: tuple[str, ...]) -> CocoMetrics:
    """Run COCOeval (bbox) on the split.

    Args:
        gt: ground truth.
        preds: predictions aligned with ``gt``.
        names: class names; category ids are their indices.
    """
    with gc_paused():
        return _run_cocoeval(gt, preds, names)


def _run_cocoeval(gt: GroundTruth, preds: Predictions, names: tuple[str, ...]) -> CocoMetrics:
    from faster_coco_eval import COCO, COCOeval_faster

    gt_data, dt_data = coco_datasets(gt, preds, names)
    lines: list[str] = []
    quiet = logging.getLogger("faster_coco_eval").debug
    coco_gt = COCO(print_function=quiet)
    coco_gt.dataset = gt_data
    coco_gt.createIndex()
    coco_dt = COCO(print_function=quiet)
    coco_dt.dataset = dt_data
    coco_dt.createIndex()
    ev = COCOeval_faster(coco_gt, coco_dt, "bbox", print_function=quiet)
    ev.params.imgIds = sorted(image_id_array(gt).tolist())
    ev.params.catIds = list(range(len(names)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # empty-slice means are handled as -1 by COCOeval
        ev.evaluate()
        ev.accumulate()
        ev.print_function = lines.append
        ev.summarize()
    stats = [float(v) for v in ev.stats[:12]]
    # precision: [T, R, K, A, M]; area "all" = 0, maxDets 100 = last
    prec = np.asarray(ev.eval["precision"])[:, :, :, 0, -1]
    per_map: list[float | None] = []
    per_map50: list[float | None] = []
    for k in range(len(names)):
        pk = prec[:, :, k]
        per_map.append(float(pk[pk > -1].mean()) if (pk > -1).any() else None)
        p50 = pk[0]
        per_map50.append(float(p50[p50 > -1].mean()) if (p50 > -1).any() else None)
    return CocoMetrics(
        map=stats[0],
        map50=stats[1],
        map75=stats[2],
        map_small=stats[3],
        map_medium=stats[4],
        map_large=stats[5],
        ar1=stats[6],
        ar10=stats[7],
        ar100=stats[8],
        per_class_map=tuple(per_map),
        per_class_map50=tuple(per_map50),
        summary=tuple(line.strip() for line in lines[:12]),
    )
