"""Evaluation plots (matplotlib, Agg): precision-recall curves, F1-confidence curve, confusion
matrix, and example images with ground truth beside predictions.

Curves and the confusion matrix follow the YOLOv5 protocol (:mod:`wtkit.eval.yolo_protocol`).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from wtkit.eval.inputs import GroundTruth, Predictions
from wtkit.eval.metrics import EvalResult
from wtkit.eval.yolo_protocol import confusion_matrix
from wtkit.fsio import atomic_write_bytes

_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")


def _figure(*args, **kwargs):
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    return Figure(*args, **kwargs)


def _save(fig, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi)
    return atomic_write_bytes(path, buf.getvalue())


def plot_pr_curves(result: EvalResult, path: Path) -> Path:
    """Precision-recall curve (IoU 0.5) of every class with ground truth, and their mean."""
    s = result.yolo.stats
    fig = _figure(figsize=(7, 5.5), dpi=120, layout="constrained")
    ax = fig.add_subplot()
    for i, c in enumerate(s.classes):
        ax.plot(
            s.px,
            s.pr_curve[i],
            lw=1.5,
            color=_COLORS[i % len(_COLORS)],
            label=f"{result.names[c]}  AP@.5 {s.ap[i, 0]:.3f}",
        )
    if len(s.classes):
        ax.plot(s.px, s.pr_curve.mean(0), lw=3, color="black", label=f"all classes  mAP@.5 {result.yolo.map50:.3f}")
    ax.set(
        xlabel="Recall",
        ylabel="Precision",
        xlim=(0, 1),
        ylim=(0, 1.02),
        title="Precision-recall (YOLOv5 protocol, IoU 0.5)",
    )
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=9)
    return _save(fig, path)


def plot_f1_curve(result: EvalResult, path: Path) -> Path:
    """F1 against confidence for every class with ground truth; the mean's best point marked."""
    s = result.yolo.stats
    fig = _figure(figsize=(7, 5.5), dpi=120, layout="constrained")
    ax = fig.add_subplot()
    for i, c in enumerate(s.classes):
        ax.plot(s.px, s.f1_curve[i], lw=1.5, color=_COLORS[i % len(_COLORS)], label=result.names[c])
    title = "F1 against confidence"
    if len(s.classes):
        mean = s.f1_curve.mean(0)
        ax.plot(s.px, mean, lw=3, color="black", label="all classes")
        ax.axvline(s.best_conf, color="gray", ls="--", lw=1)
        ax.plot([s.best_conf], [mean[int(np.argmin(np.abs(s.px - s.best_conf)))]], "o", color="black")
        title += f"\nbest mean F1 {result.yolo.f1:.3f} at confidence {s.best_conf:.3f} (dashed)"
    ax.set(xlabel="Confidence", ylabel="F1", xlim=(0, 1), ylim=(0, 1.02), title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=9)
    return _save(fig, path)


def dataset_confusion_matrix(
    gt: GroundTruth, preds: Predictions, nc: int, conf: float = 0.25, iou_thres: float = 0.45
) -> np.ndarray:
    """Sum of :func:`~wtkit.eval.yolo_protocol.confusion_matrix` over every image: int [nc+1, nc+1]."""
    m = np.zeros((nc + 1, nc + 1), np.int64)
    for i in range(len(gt)):
        gb, gc = gt.image(i)
        db, dconf, dc = preds.image(i)
        m += confusion_matrix(gb, gc, db, dconf, dc, nc, conf=conf, iou_thres=iou_thres)
    return m


def plot_confusion_matrix(matrix: np.ndarray, names: tuple[str, ...], path: Path, conf: float = 0.25) -> Path:
    """Confusion matrix, each column (true class) normalised to 1, with counts in the cells."""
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
    gt: GroundTruth, preds: Predictions, names: tuple[str, ...], path: Path, n: int = 4, conf: float = 0.25
) -> Path | None:
    """Up to ``n`` images (evenly spread over the split): ground truth left, predictions right."""
    import cv2

    if not len(gt) or any(p is None for p in gt.paths):
        return None
    picks = sorted(set(np.linspace(0, len(gt) - 1, min(n, len(gt))).round().astype(int).tolist()))
    fig = _figure(figsize=(11, 3.9 * len(picks)), dpi=110, layout="constrained")
    axes = fig.subplots(len(picks), 2, squeeze=False)
    for row, i in enumerate(picks):
        img = cv2.imread(str(gt.paths[i]), cv2.IMREAD_COLOR)
        if img is None:
            continue
        img = img[:, :, ::-1]
        gb, gc = gt.image(i)
        db, dconf, dc = preds.image(i)
        keep = dconf >= conf
        _draw(axes[row, 0], img, gb, gc, names)
        axes[row, 0].set_title(f"{gt.stems[i]}: ground truth ({len(gc)})", fontsize=10)
        _draw(axes[row, 1], img, db[keep], dc[keep], names, dconf[keep])
        axes[row, 1].set_title(f"{gt.stems[i]}: predictions, conf >= {conf:g} ({int(keep.sum())})", fontsize=10)
    return _save(fig, path)


def save_eval_plots(out_dir: str | Path, gt: GroundTruth, preds: Predictions, result: EvalResult) -> list[Path]:
    """Write ``pr_curve.png``, ``f1_curve.png``, ``confusion_matrix.png`` and ``examples.png``.

    Returns:
        The files written.
    """
    out = Path(out_dir)
    written = [
        plot_pr_curves(result, out / "pr_curve.png"),
        plot_f1_curve(result, out / "f1_curve.png"),
        plot_confusion_matrix(
            dataset_confusion_matrix(gt, preds, len(result.names)), result.names, out / "confusion_matrix.png"
        ),
    ]
    examples = plot_examples(gt, preds, result.names, out / "examples.png")
    if examples is not None:
        written.append(examples)
    return written
