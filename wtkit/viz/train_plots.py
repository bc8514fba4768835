"""Training plots: label statistics, a grid of batch images with boxes, loss and mAP curves.

Matplotlib is used through its object API with the Agg canvas (no pyplot global state, no
display); image grids are drawn with OpenCV. Outputs are written atomically.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from wtkit.fsio import atomic_write_bytes

_COLORS = ((255, 56, 56), (56, 156, 255), (60, 200, 60), (255, 178, 29), (207, 63, 255), (0, 212, 187),
           (255, 112, 31), (146, 204, 23))


def _color(k: int) -> tuple[int, int, int]:
    return _COLORS[k % len(_COLORS)]


def _save_figure(fig, path: Path, dpi: int = 100) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fmt = "jpg" if path.suffix.lower() in (".jpg", ".jpeg") else "png"
    fig.savefig(buf, format=fmt, dpi=dpi)
    return atomic_write_bytes(path, buf.getvalue())


def plot_labels(labels: Sequence[np.ndarray], names: Sequence[str], path: str | Path) -> Path:
    """Class histogram, box centres and box sizes of a split.

    Args:
        labels: per image, [n, 5] ``class, cx, cy, w, h`` normalised.
        names: class names.
        path: output image (``.jpg`` or ``.png``).
    """
    from matplotlib.figure import Figure

    lb = np.concatenate([np.zeros((0, 5), np.float32), *labels], 0)
    nc = len(names)
    fig = Figure(figsize=(12, 4))
    ax = fig.subplots(1, 3)
    counts = np.bincount(lb[:, 0].astype(int), minlength=nc)[:nc]
    ax[0].bar(range(nc), counts, color=[np.array(_color(k)) / 255 for k in range(nc)])
    ax[0].set_xticks(range(nc), list(names), rotation=45 if nc > 6 else 0)
    ax[0].set_ylabel("instances")
    for k in range(nc):
        sel = lb[:, 0] == k
        c = np.array(_color(k)) / 255
        ax[1].scatter(lb[sel, 1], lb[sel, 2], s=2, alpha=0.4, color=c, label=names[k])
        ax[2].scatter(lb[sel, 3], lb[sel, 4], s=2, alpha=0.4, color=c)
    ax[1].set(xlim=(0, 1), ylim=(1, 0), xlabel="x", ylabel="y", title="box centres")
    ax[2].set(xlim=(0, 1), ylim=(0, 1), xlabel="width", ylabel="height", title="box sizes")
    if nc <= 10:
        ax[1].legend(markerscale=4, fontsize=8)
    fig.tight_layout()
    return _save_figure(fig, Path(path))


def plot_batch(
    images,
    targets,
    names: Sequence[str],
    path: str | Path,
    preds: Sequence | None = None,
    conf: float = 0.25,
    max_images: int = 16,
) -> Path:
    """A grid of batch images with labelled boxes (``targets``) or detections (``preds``).

    Args:
        images: uint8 [B, 3, H, W] RGB (tensor or array).
        targets: [n, 6] ``image, class, cx, cy, w, h`` normalised, or None.
        names: class names.
        path: output image.
        preds: per image [n, 6] ``x1, y1, x2, y2, conf, class`` in image pixels; drawn when ``conf`` passes.
        max_images: at most this many tiles.
    """
    imgs = np.asarray(images[:max_images].cpu() if hasattr(images, "cpu") else images[:max_images])
    b, _, h, w = imgs.shape
    cols = int(np.ceil(np.sqrt(b)))
    rows = int(np.ceil(b / cols))
    scale = min(1.0, 1920 / (cols * max(h, w)))
    th, tw = int(h * scale), int(w * scale)
    canvas = np.full((rows * th, cols * tw, 3), 255, np.uint8)
    tg = None if targets is None else np.asarray(targets.cpu() if hasattr(targets, "cpu") else targets)
    for i in range(b):
        tile = cv2.resize(np.ascontiguousarray(imgs[i].transpose(1, 2, 0)), (tw, th))
        boxes: list[tuple[np.ndarray, int, float | None]] = []
        if tg is not None:
            for row in tg[tg[:, 0] == i]:
                cx, cy, bw, bh = row[2:6] * [tw, th, tw, th]
                boxes.append((np.array([cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2]), int(row[1]), None))
        if preds is not None and i < len(preds):
            p = np.asarray(preds[i].cpu() if hasattr(preds[i], "cpu") else preds[i]).reshape(-1, 6)
            for row in p[p[:, 4] >= conf][:50]:
                boxes.append((row[:4] * scale, int(row[5]), float(row[4])))
        for xyxy, k, score in boxes:
            x1, y1, x2, y2 = (int(round(v)) for v in xyxy)
            cv2.rectangle(tile, (x1, y1), (x2, y2), _color(k), 2)
            text = names[k] if 0 <= k < len(names) else str(k)
            if score is not None:
                text += f" {score:.2f}"
            cv2.putText(tile, text, (x1 + 2, max(y1 - 3, 10)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, _color(k), 1,
                        cv2.LINE_AA)
        r, c = divmod(i, cols)
        canvas[r * th : (r + 1) * th, c * tw : (c + 1) * tw] = tile
        cv2.rectangle(canvas, (c * tw, r * th), ((c + 1) * tw - 1, (r + 1) * th - 1), (255, 255, 255), 1)
    ok, enc = cv2.imencode(Path(path).suffix or ".jpg", cv2.cvtColor(canvas, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError(f"cannot encode {path}")
    return atomic_write_bytes(path, enc.tobytes())


def plot_results(history: Sequence[dict[str, float]], path: str | Path) -> Path:
    """Loss curves (train and validation) and P, R, mAP curves per epoch from results rows."""
    from matplotlib.figure import Figure

    keys = ("train/box_loss", "train/obj_loss", "train/cls_loss", "metrics/precision", "metrics/recall",
            "val/box_loss", "val/obj_loss", "val/cls_loss", "metrics/mAP_0.5", "metrics/mAP_0.5:0.95")
    fig = Figure(figsize=(15, 6))
    axes = fig.subplots(2, 5).ravel()
    epochs = [r["epoch"] for r in history]
    for ax, k in zip(axes, keys, strict=True):
        ax.plot(epochs, [r[k] for r in history], marker=".", linewidth=1.5)
        ax.set_title(k, fontsize=10)
        ax.set_xlabel("epoch")
    fig.tight_layout()
    return _save_figure(fig, Path(path))
