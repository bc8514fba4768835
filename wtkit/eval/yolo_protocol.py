"""The YOLOv5 evaluation protocol as small pure numpy functions.

This reproduces how YOLOv5's ``val.py`` scores detections so wtkit's numbers compare with
published YOLOv5 results; it is *not* the COCO protocol (see :mod:`wtkit.eval.coco_protocol`).

* Matching, per image and IoU threshold: candidate (label, detection) pairs have IoU >= t and the
  same class. Pairs are ranked by IoU (highest first); each detection keeps its best pair; then
  each label keeps, among the remaining pairs, the one with the lowest detection index (the most
  confident detection, since detections are sorted by confidence). The kept detections are true
  positives at that threshold.
* AP per class: precision and recall over the confidence-sorted detections, sentinels
  (recall 0, precision 1) and (recall 1, precision 0), the monotone precision envelope,
  linear interpolation at 101 recall points, trapezoid rule ("interp").
* P, R, F1 at the single confidence that maximises the box-smoothed mean F1 over 1000 confidence
  points.

Boxes are xyxy pixels; IoU is computed without the +1 pixel convention.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wtkit.detect.boxes import box_iou

IOU_THRESHOLDS = np.linspace(0.5, 0.95, 10)
"""The ten IoU thresholds 0.50, 0.55, ..., 0.95."""

_EPS = 1e-16


def _paired_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Element-wise IoU of two [n, 4] xyxy arrays."""
    iw = np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0])
    ih = np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1])
    inter = np.clip(iw, 0, None) * np.clip(ih, 0, None)
    union = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1]) + (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1]) - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


def match_pairs(
    label_idx: np.ndarray,
    det_idx: np.ndarray,
    iou: np.ndarray,
    n_det: int,
    thresholds: np.ndarray = IOU_THRESHOLDS,
) -> np.ndarray:
    """Mark true positives from candidate (label, detection) pairs with the YOLOv5 rules.

    Indices may be global over many images (pairs only ever join a label and a detection of the
    same image and class); within an image, a lower detection index must mean a higher confidence.

    Args:
        label_idx: int [k] label index of each candidate pair.
        det_idx: int [k] detection index of each pair.
        iou: float [k] IoU of each pair.
        n_det: number of detections.
        thresholds: [t] IoU thresholds.

    Returns:
        bool [n_det, t]: detection is a true positive at that threshold.
    """
    correct = np.zeros((n_det, len(thresholds)), bool)
    label_idx, det_idx, iou = np.asarray(label_idx), np.asarray(det_idx), np.asarray(iou, np.float64)
    if len(iou) == 0:
        return correct
    # Rank by IoU descending (ties: detection, then label index). The pairs with IoU >= t are a prefix
    # of this order, so a detection's best pair is the same at every threshold it reaches.
    order = np.lexsort((label_idx, det_idx, -iou))
    label_idx, det_idx, iou = label_idx[order], det_idx[order], iou[order]
    _, first = np.unique(det_idx, return_index=True)
    lab, det, best = label_idx[first], det_idx[first], iou[first]
    # Per label, the lowest detection index among the pairs still standing at threshold t.
    order = np.lexsort((det, lab))
    lab, det, best = lab[order], det[order], best[order]
    for j, t in enumerate(thresholds):
        idx = np.flatnonzero(best >= t)
        if len(idx) == 0:
            continue
        head = np.ones(len(idx), bool)
        head[1:] = lab[idx[1:]] != lab[idx[:-1]]
        correct[det[idx[head]], j] = True
    return correct


def match_detections(
    gt_boxes: np.ndarray,
    gt_cls: np.ndarray,
    det_boxes: np.ndarray,
    det_cls: np.ndarray,
    thresholds: np.ndarray = IOU_THRESHOLDS,
) -> np.ndarray:
    """True-positive flags for one image's detections (sorted by confidence, highest first).

    Args:
        gt_boxes: [n, 4] xyxy labels.
        gt_cls: [n] label classes.
        det_boxes: [m, 4] xyxy detections.
        det_cls: [m] detection classes.
        thresholds: [t] IoU thresholds.

    Returns:
        bool [m, t].
    """
    iou = box_iou(gt_boxes, det_boxes)
    iou = np.where(np.asarray(gt_cls)[:, None] == np.asarray(det_cls)[None, :], iou, 0.0)
    li, di = np.nonzero(iou >= thresholds.min())
    return match_pairs(li, di, iou[li, di], len(det_cls), thresholds)


def match_dataset(
    gt_img: np.ndarray,
    gt_boxes: np.ndarray,
    gt_cls: np.ndarray,
    det_img: np.ndarray,
    det_boxes: np.ndarray,
    det_cls: np.ndarray,
    thresholds: np.ndarray = IOU_THRESHOLDS,
) -> np.ndarray:
    """:func:`match_detections` for every image at once, vectorised over the whole dataset.

    Args:
        gt_img, gt_boxes, gt_cls: all labels: image index [n], xyxy [n, 4], class [n].
        det_img, det_boxes, det_cls: all detections: image index [m], xyxy [m, 4], class [m];
            within an image, ordered by confidence (highest first).
        thresholds: [t] IoU thresholds.

    Returns:
        bool [m, t] true-positive flags.
    """
    gt_img, det_img = np.asarray(gt_img, np.int64), np.asarray(det_img, np.int64)
    gt_cls, det_cls = np.asarray(gt_cls, np.int64), np.asarray(det_cls, np.int64)
    n_det = len(det_cls)
    if n_det == 0 or len(gt_cls) == 0:
        return np.zeros((n_det, len(thresholds)), bool)
    nc = int(max(gt_cls.max(), det_cls.max())) + 1
    g_key = gt_img * nc + gt_cls
    d_key = det_img * nc + det_cls
    # detections grouped by (image, class): each label pairs with one contiguous run of them
    d_order = np.argsort(d_key, kind="stable")
    d_sorted = d_key[d_order]
    start = np.searchsorted(d_sorted, g_key, side="left")
    count = np.searchsorted(d_sorted, g_key, side="right") - start
    n_pairs = int(count.sum())
    if n_pairs == 0:
        return np.zeros((n_det, len(thresholds)), bool)
    label = np.repeat(np.arange(len(g_key)), count)
    run_start = np.repeat(np.cumsum(count) - count, count)
    det = d_order[np.repeat(start, count) + (np.arange(n_pairs) - run_start)]
    iou = _paired_iou(np.asarray(gt_boxes, np.float64)[label], np.asarray(det_boxes, np.float64)[det])
    keep = iou >= thresholds.min()
    return match_pairs(label[keep], det[keep], iou[keep], n_det, thresholds)


def compute_ap(recall: np.ndarray, precision: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """YOLOv5 'interp' AP of one precision-recall curve.

    Args:
        recall: [n] recall after each detection (non-decreasing).
        precision: [n] precision after each detection.

    Returns:
        (ap, envelope precision [n+2], recall with sentinels [n+2]).
    """
    mrec = np.concatenate(([0.0], np.asarray(recall, np.float64), [1.0]))
    mpre = np.concatenate(([1.0], np.asarray(precision, np.float64), [0.0]))
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]
    x = np.linspace(0.0, 1.0, 101)
    y = np.interp(x, mrec, mpre)
    ap = float(np.sum((y[1:] + y[:-1]) * 0.5 * np.diff(x)))
    return ap, mpre, mrec


def smooth(y: np.ndarray, fraction: float = 0.1) -> np.ndarray:
    """Box filter of width ``round(len(y)·fraction·2)//2 + 1`` (101 for 1000 points), edges padded.

    Returns:
        An array of the same length as ``y``.
    """
    y = np.asarray(y, np.float64)
    nf = round(len(y) * fraction * 2) // 2 + 1
    pad = np.ones(nf // 2)
    yp = np.concatenate((pad * y[0], y, pad * y[-1]))
    return np.convolve(yp, np.ones(nf) / nf, mode="valid")[: len(y)]


@dataclass(frozen=True)
class YoloClassStats:
    """Output of :func:`ap_per_class`.

    Attributes:
        classes: int [k] the classes that have labels (the only ones scored).
        n_labels: int [k] labels per scored class.
        precision, recall, f1: [k] at the best-F1 confidence.
        ap: [k, t] AP per class and IoU threshold.
        best_conf: the confidence at which precision/recall/F1 are reported.
        px: [1000] confidence grid 0..1 of the curves.
        p_curve, r_curve, f1_curve: [k, 1000] precision/recall/F1 against confidence.
        pr_curve: [k, 1000] envelope precision at recall ``px`` (IoU 0.5).
    """

    classes: np.ndarray
    n_labels: np.ndarray
    precision: np.ndarray
    recall: np.ndarray
    f1: np.ndarray
    ap: np.ndarray
    best_conf: float
    px: np.ndarray
    p_curve: np.ndarray
    r_curve: np.ndarray
    f1_curve: np.ndarray
    pr_curve: np.ndarray


def ap_per_class(tp: np.ndarray, conf: np.ndarray, pred_cls: np.ndarray, target_cls: np.ndarray) -> YoloClassStats:
    """Per-class AP, and P/R/F1 at the best mean-F1 confidence (YOLOv5 ``ap_per_class``).

    Classes with labels but no detections get AP 0; classes with detections but no labels are
    ignored.

    Args:
        tp: bool [n, t] true-positive flags per detection and IoU threshold.
        conf: [n] detection confidences.
        pred_cls: [n] detection classes.
        target_cls: [m] the class of every label.
    """
    tp = np.asarray(tp, bool)
    tp = tp.reshape(len(conf), tp.shape[-1] if tp.ndim == 2 else 1)
    n_t = tp.shape[1]
    order = np.argsort(-np.asarray(conf, np.float64), kind="stable")
    tp, conf, pred_cls = tp[order], np.asarray(conf, np.float64)[order], np.asarray(pred_cls)[order]
    classes, n_labels = np.unique(np.asarray(target_cls, np.int64), return_counts=True)
    k = len(classes)
    px = np.linspace(0, 1, 1000)
    ap = np.zeros((k, n_t))
    p_curve, r_curve, pr_curve = np.zeros((k, 1000)), np.zeros((k, 1000)), np.zeros((k, 1000))
    for ci, c in enumerate(classes):
        sel = pred_cls == c
        if not sel.any():
            continue
        tpc = np.cumsum(tp[sel], axis=0)
        fpc = np.cumsum(~tp[sel], axis=0)
        recall = tpc / (n_labels[ci] + _EPS)
        precision = tpc / (tpc + fpc)
        # curves against confidence: conf is descending, np.interp needs ascending x
        r_curve[ci] = np.interp(-px, -conf[sel], recall[:, 0], left=0)
        p_curve[ci] = np.interp(-px, -conf[sel], precision[:, 0], left=1)
        for j in range(n_t):
            ap[ci, j], mpre, mrec = compute_ap(recall[:, j], precision[:, j])
            if j == 0:
                pr_curve[ci] = np.interp(px, mrec, mpre)
    f1_curve = 2 * p_curve * r_curve / (p_curve + r_curve + _EPS)
    best = int(smooth(f1_curve.mean(0), 0.1).argmax()) if k else 0
    return YoloClassStats(
        classes=classes,
        n_labels=n_labels,
        precision=p_curve[:, best],
        recall=r_curve[:, best],
        f1=f1_curve[:, best],
        ap=ap,
        best_conf=float(px[best]),
        px=px,
        p_curve=p_curve,
        r_curve=r_curve,
        f1_curve=f1_curve,
        pr_curve=pr_curve,
    )


def confusion_matrix(
    gt_boxes: np.ndarray,
    gt_cls: np.ndarray,
    det_boxes: np.ndarray,
    det_conf: np.ndarray,
    det_cls: np.ndarray,
    nc: int,
    conf: float = 0.25,
    iou_thres: float = 0.45,
) -> np.ndarray:
    """YOLOv5-style confusion matrix of one image (add the results over images).

    Detections with confidence > ``conf`` are matched to labels class-agnostically at
    IoU > ``iou_thres`` (one to one, best IoU first).

    Returns:
        int64 [nc+1, nc+1]: rows = predicted class, columns = true class; index ``nc`` is the
        background (row ``nc``: missed labels; column ``nc``: detections with no label).
    """
    m = np.zeros((nc + 1, nc + 1), np.int64)
    keep = np.asarray(det_conf) > conf
    det_boxes, det_cls = np.asarray(det_boxes).reshape(-1, 4)[keep], np.asarray(det_cls)[keep].astype(np.int64)
    gt_cls = np.asarray(gt_cls, np.int64)
    iou = box_iou(gt_boxes, det_boxes)
    li, di = np.nonzero(iou > iou_thres)
    if len(li):
        v = iou[li, di]
        order = np.lexsort((di, li, -v))
        li, di, v = li[order], di[order], v[order]
        _, first = np.unique(di, return_index=True)
        li, di, v = li[first], di[first], v[first]
        order = np.lexsort((di, -v))
        li, di = li[order], di[order]
        _, first = np.unique(li, return_index=True)
        li, di = li[first], di[first]
    matched_gt = np.zeros(len(gt_cls), bool)
    matched_gt[li] = True
    matched_dt = np.zeros(len(det_cls), bool)
    matched_dt[di] = True
    np.add.at(m, (det_cls[di], gt_cls[li]), 1)
    np.add.at(m, (np.full((~matched_gt).sum(), nc), gt_cls[~matched_gt]), 1)
    np.add.at(m, (det_cls[~matched_dt], np.full((~matched_dt).sum(), nc)), 1)
    return m
