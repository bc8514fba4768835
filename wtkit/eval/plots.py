"""The figures of ``wtkit eval --map --plots DIR``: what they show, computed from the scores.

The YOLOv5 protocol's precision-recall and F1 curves (:class:`~wtkit.eval.yolo_protocol.YoloClassStats`),
its confusion matrix summed over the split (:func:`~wtkit.eval.yolo_protocol.confusion_matrix`) and
a few images spread over the split; :mod:`wtkit.viz.eval_plots` draws them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wtkit.eval.inputs import GroundTruth, Predictions
from wtkit.eval.metrics import EvalResult
from wtkit.eval.yolo_protocol import confusion_matrix
from wtkit.viz.eval_plots import ExampleImage, F1Curves, PrCurves

CONF = 0.25
"""Confidence from which detections count in the confusion matrix and the example images."""
IOU = 0.45
"""IoU from which a detection matches a label in the confusion matrix."""


def dataset_confusion_matrix(
    gt: GroundTruth, preds: Predictions, nc: int, conf: float = CONF, iou_thres: float = IOU
) -> np.ndarray:
    """Sum of :func:`~wtkit.eval.yolo_protocol.confusion_matrix` over every image: int [nc+1, nc+1]."""
    m = np.zeros((nc + 1, nc + 1), np.int64)
    for i in range(len(gt)):
        gb, gc = gt.image(i)
        db, dconf, dc = preds.image(i)
        m += confusion_matrix(gb, gc, db, dconf, dc, nc, conf=conf, iou_thres=iou_thres)
    return m


def pr_curves(result: EvalResult) -> PrCurves:
    """The precision-recall curves (IoU 0.5) of the classes with ground truth, and their mean."""
    s = result.yolo.stats
    return PrCurves(
        recall=s.px,
        precision=s.pr_curve,
        names=tuple(result.names[c] for c in s.classes),
        ap50=tuple(float(s.ap[i, 0]) for i in range(len(s.classes))),
        mean_precision=s.pr_curve.mean(0) if len(s.classes) else None,
        map50=result.yolo.map50,
    )


def f1_curves(result: EvalResult) -> F1Curves:
    """The F1-confidence curves of the classes with ground truth, their mean and its best point."""
    s = result.yolo.stats
    mean = s.f1_curve.mean(0) if len(s.classes) else None
    marker = float(mean[int(np.argmin(np.abs(s.px - s.best_conf)))]) if mean is not None else 0.0
    return F1Curves(
        confidence=s.px,
        f1=s.f1_curve,
        names=tuple(result.names[c] for c in s.classes),
        mean_f1=mean,
        best_conf=s.best_conf,
        best_f1=result.yolo.f1,
        marker_f1=marker,
    )


def example_images(gt: GroundTruth, preds: Predictions, n: int = 4) -> list[ExampleImage]:
    """Up to ``n`` images evenly spread over the split (none when ``gt`` has no image files)."""
    if not len(gt) or any(p is None for p in gt.paths):
        return []
    picks = sorted(set(np.linspace(0, len(gt) - 1, min(n, len(gt))).round().astype(int).tolist()))
    out = []
    for i in picks:
        gb, gc = gt.image(i)
        db, dconf, dc = preds.image(i)
        out.append(ExampleImage(Path(gt.paths[i]), gt.stems[i], gb, gc, db, dconf, dc))
    return out


def save_eval_plots(out_dir: str | Path, gt: GroundTruth, preds: Predictions, result: EvalResult) -> list[Path]:
    """Write ``pr_curve.png``, ``f1_curve.png``, ``confusion_matrix.png`` and (when ``gt`` has image
    files) ``examples.png`` into ``out_dir``.

    Returns:
        The files written.
    """
    from wtkit.viz.eval_plots import plot_confusion_matrix, plot_examples, plot_f1_curve, plot_pr_curves

    out = Path(out_dir)
    matrix = dataset_confusion_matrix(gt, preds, len(result.names))
    written = [
        plot_pr_curves(pr_curves(result), out / "pr_curve.png"),
        plot_f1_curve(f1_curves(result), out / "f1_curve.png"),
        plot_confusion_matrix(matrix, result.names, out / "confusion_matrix.png", conf=CONF),
    ]
    examples = example_images(gt, preds)
    if examples:
        written.append(plot_examples(examples, result.names, out / "examples.png", conf=CONF))
    return written
