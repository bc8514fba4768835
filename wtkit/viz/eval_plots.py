"""Evaluation plots (matplotlib, Agg): precision-recall curves, F1-confidence curve, confusion
matrix, and example images with ground truth beside predictions.

These functions draw what they are given (plain arrays in the dataclasses below); what to draw is
computed by :mod:`wtkit.eval.plots` (the YOLOv5 protocol's curves and confusion matrix).
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wtkit.fsio import atomic_write_bytes

_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")


@dataclass(frozen=True)
class PrCurves:
    """Precision-recall curves (IoU 0.5) of the classes with ground truth.

    Attributes:
        recall: [m] the recall grid.
        precision: [k, m] precision of each class at ``recall``.
        names: [k] the class names.
        ap50: [k] AP@.5 of each class (in the legend).
        mean_precision: [m] mean over the classes (None when there are none).
        map50: mAP@.5 (in the legend).
    """

    recall: np.ndarray
    precision: np.ndarray
    names: tuple[str, ...]
    ap50: tuple[float, ...]
    mean_precision: np.ndarray | None
    map50: float


@dataclass(frozen=True)
class F1Curves:
    """F1 against confidence of the classes with ground truth.

    Attributes:
        confidence: [m] the confidence grid.
        f1: [k, m] F1 of each class at ``confidence``.
        names: [k] the class names.
        mean_f1: [m] mean over the classes (None when there are none: nothing else is drawn).
        best_conf: the confidence of the reported precision and recall (dashed line).
        best_f1: the mean F1 reported at ``best_conf`` (in the title).
        marker_f1: height of the mean curve's marker at ``best_conf``.
    """

    confidence: np.ndarray
    f1: np.ndarray
    names: tuple[str, ...]
    mean_f1: np.ndarray | None
    best_conf: float
    best_f1: float
    marker_f1: float


@dataclass(frozen=True)
class ExampleImage:
    """One image of ``examples.png``: its file, ground truth and predictions (boxes xyxy pixels).

    Attributes:
        path: the image file (a row stays empty when it cannot be read).
        title: the image id.
        gt_boxes, gt_classes: [n, 4], [n] labelled boxes.
        boxes, conf, classes: [p, 4], [p], [p] predictions (those from the plot's ``conf`` are drawn).
    """

    path: Path
    title: str
    gt_boxes: np.ndarray
    gt_classes: np.ndarray
    boxes: np.ndarray
    conf: np.ndarray
    classes: np.ndarray


def _figure(*args, **kwargs):
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    return Figure(*args, **kwargs)


def _save(fig, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi)
    return atomic_write_bytes(path, buf.getvalue())


def plot_pr_curves(curves: PrCurves, path: Path) -> Path:
    """Precision-recall curve (IoU 0.5) of every class with ground truth, and their mean."""
    fig = _figure(figsize=(7, 5.5), dpi=120, layout="constrained")
    ax = fig.add_subplot()
    for i, name in enumerate(curves.names):
        ax.plot(
            curves.recall,
            curves.precision[i],
            lw=1.5,
            color=_COLORS[i % len(_COLORS)],
            label=f"{name}  AP@.5 {curves.ap50[i]:.3f}",
        )
    if curves.mean_precision is not None:
        ax.plot(
            curves.recall,
            curves.mean_precision,
            lw=3,
            color="black",
            label=f"all classes  mAP@.5 {curves.map50:.3f}",
        )
    ax.set(
        xlabel="Recall",
        ylabel="Precision",
        xlim=(0, 1),
        ylim=(0, 1.02),
        title="Precision-recall (YOLOv5 protocol, IoU 0.5)",
    )
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:  # no curve at all: nothing to name
        ax.legend(loc="best", fontsize=9)
    return _save(fig, path)


def plot_f1_curve(curves: F1Curves, path: Path) -> Path:
    """F1 against confidence for every class with ground truth; the mean's best point marked."""
    fig = _figure(figsize=(7, 5.5), dpi=120, layout="constrained")
    ax = fig.add_subplot()
    for i, name in enumerate(curves.names):
        ax.plot(curves.confidence, curves.f1[i], lw=1.5, color=_COLORS[i % len(_COLORS)], label=name)
    title = "F1 against confidence"
    if curves.mean_f1 is not None:
        ax.plot(curves.confidence, curves.mean_f1, lw=3, color="black", label="all classes")
        ax.axvline(curves.best_conf, color="gray", ls="--", lw=1)
        ax.plot([curves.best_conf], [curves.marker_f1], "o", color="black")
        title += f"\nbest mean F1 {curves.best_f1:.3f} at confidence {curves.best_conf:.3f} (dashed)"
    ax.set(xlabel="Confidence", ylabel="F1", xlim=(0, 1), ylim=(0, 1.02), title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=9)
    return _save(fig, path)


def plot_confusion_matrix(matrix: np.ndarray, names: Sequence[str], path: Path, conf: float = 0.25) -> Path:
    """Confusion matrix, each column (true class) normalised to 1, with counts in the cells.

    Args:
        matrix: int [nc + 1, nc + 1] counts, rows predicted, columns true; the last row and column
            are the background (spurious detections, missed labels).
        names: [nc] class names.
        path: the PNG written.
        conf: the confidence the detections were counted from (in the title).
    """
    labels = [*names, "background"]
    n = len(labels)
    col = matrix.sum(0, keepdims=True)
    norm = np.divide(matrix, col, out=np.zeros(matrix.shape), where=col > 0)
    size = max(4.5, 1.1 * n + 2)
    fig = _figure(figsize=(size + 1, size), dpi=120, layout="constrained")
    ax = fig.add_subplot()
    im = ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    fig.colorbar(im, ax=ax, fraction=0.046, label="fraction of the true class")
    for r in range(n):
        for c in range(n):
            if matrix[r, c]:
                ax.text(
                    c,
                    r,
                    f"{norm[r, c]:.2f}\n({matrix[r, c]})",
                    ha="center",
                    va="center",
                    fontsize=9,
                    color="white" if norm[r, c] > 0.5 else "black",
                )
    ax.set_xticks(range(n), labels, rotation=30, ha="right")
    ax.set_yticks(range(n), labels)
    ax.set(
        xlabel="True",
        ylabel="Predicted",
        title=f"Confusion matrix (conf > {conf:g}, IoU > 0.45; background: missed / spurious)",
    )
    return _save(fig, path)


def _draw(ax, img: np.ndarray, boxes: np.ndarray, classes: np.ndarray, names, conf=None) -> None:
    from matplotlib.patches import Rectangle

    ax.imshow(img)
    for k, (b, c) in enumerate(zip(boxes, classes, strict=True)):
        color = _COLORS[int(c) % len(_COLORS)]
        ax.add_patch(Rectangle((b[0], b[1]), b[2] - b[0], b[3] - b[1], fill=False, lw=1.8, ec=color))
        text = names[int(c)] if conf is None else f"{names[int(c)]} {conf[k]:.2f}"
        inside = b[1] < 0.05 * img.shape[0]  # near the top edge: label inside the box
        ax.text(
            max(float(b[0]), 0.0),
            b[1] + 2 if inside else b[1] - 2,
            text,
            fontsize=7,
            color="white",
            va="top" if inside else "bottom",
            clip_on=True,
            bbox={"fc": color, "ec": "none", "pad": 1, "alpha": 0.85},
        )
    ax.set_axis_off()


def plot_examples(
    examples: Sequence[ExampleImage], names: Sequence[str], path: Path, conf: float = 0.25
) -> Path:
    """One row per example: ground truth left, predictions from confidence ``conf`` right."""
    import cv2

    if not examples:
        raise ValueError("plot_examples: no example to draw")
    fig = _figure(figsize=(11, 3.9 * len(examples)), dpi=110, layout="constrained")
    axes = fig.subplots(len(examples), 2, squeeze=False)
    for row, ex in enumerate(examples):
        img = cv2.imread(str(ex.path), cv2.IMREAD_COLOR)
        if img is None:
            continue
        img = img[:, :, ::-1]
        keep = ex.conf >= conf
        _draw(axes[row, 0], img, ex.gt_boxes, ex.gt_classes, names)
        axes[row, 0].set_title(f"{ex.title}: ground truth ({len(ex.gt_classes)})", fontsize=10)
        _draw(axes[row, 1], img, ex.boxes[keep], ex.classes[keep], names, ex.conf[keep])
        axes[row, 1].set_title(f"{ex.title}: predictions, conf >= {conf:g} ({int(keep.sum())})", fontsize=10)
    return _save(fig, path)
