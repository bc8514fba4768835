"""The figures of ``wtkit eval --map --error-figures DIR``: a detector's predictions beside the
ground truth on chosen images, its most confident false positives and its largest misses.

The mistakes are chosen by :mod:`wtkit.eval.errors` and drawn by :mod:`wtkit.viz.real`
(palette PNGs small enough to commit with docs: docs/real-photos.md). Predictions count from
confidence 0.25 (:data:`~wtkit.eval.errors.FIGURE_CONF`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from wtkit.errors import ConfigError, DataError
from wtkit.eval.errors import FIGURE_CONF, worst_false_positives, worst_misses
from wtkit.eval.inputs import GroundTruth, Predictions


def _image(gt: GroundTruth, i: int) -> np.ndarray:
    import cv2

    path = gt.paths[i]
    img = cv2.imread(str(path), cv2.IMREAD_COLOR) if path is not None else None
    if img is None:
        raise DataError(f"{path if path is not None else gt.stems[i]}: not a readable image")
    return img


def _labelled(gt: GroundTruth, i: int) -> list[tuple[int, float, float, float, float]]:
    boxes, classes = gt.image(i)
    return [(int(c), *map(float, b)) for b, c in zip(boxes, classes, strict=True)]


def check_examples(gt: GroundTruth, examples: Sequence[str]) -> None:
    """Refuse an example that is not an image of the split.

    Raises:
        ConfigError: naming the first unknown id.
    """
    index = gt.index()
    for stem in examples:
        if stem not in index:
            near = ", ".join(gt.stems[:3]) + (", ..." if len(gt) > 3 else "")
            raise ConfigError(f"--example: {stem!r} is not an image of the split (image ids are file stems: {near})")


def save_error_figures(
    out_dir: str | Path,
    gt: GroundTruth,
    preds: Predictions,
    names: Sequence[str],
    examples: Sequence[str] = (),
    count: int = 6,
    width: int = 320,
) -> list[Path]:
    """Write ``examples.png`` (the images named in ``examples``, ground truth left, predictions
    right; only when ``examples`` is given), ``false_positives.png`` and ``misses.png`` (the
    ``count`` worst, one per image, two per row; a sheet with nothing to show is not written).

    Args:
        out_dir: the folder (created if needed).
        gt: ground truth with image paths.
        preds: the predictions, aligned with ``gt``.
        names: class names.
        examples: image ids (file stems) of ``gt``.
        count: false positives and misses shown.
        width: pixels per photograph.

    Returns:
        The files written.

    Raises:
        ConfigError: an example that is not an image of ``gt``.
        DataError: an image that cannot be read.
    """
    from wtkit.viz.real import comparison_sheet, highlight_sheet, write_small_png

    check_examples(gt, examples)
    out = Path(out_dir)
    written = []
    if examples:
        index = gt.index()
        items = []
        for stem in examples:
            i = index[stem]
            pb, ps, pc = preds.image(i)
            scored = [(int(c), *map(float, b), float(s)) for b, s, c in zip(pb, ps, pc, strict=True)]
            items.append((_image(gt, i), _labelled(gt, i), scored, stem))
        written.append(write_small_png(out / "examples.png", comparison_sheet(items, names, width, FIGURE_CONF)))
    fps = [
        (t.image, t.box, f"{gt.stems[t.image]}  {names[t.class_id]} {t.score:.2f}, no label")
        for t in worst_false_positives(gt, preds, count)
    ]
    missed = [
        (t.image, t.box, f"{gt.stems[t.image]}  {names[t.class_id]} missed (best IoU {t.best_iou:.2f})")
        for t in worst_misses(gt, preds, count)
    ]
    for name, chosen in (("false_positives.png", fps), ("misses.png", missed)):
        if chosen:
            items = [(_image(gt, i), box, _labelled(gt, i), text) for i, box, text in chosen]
            written.append(write_small_png(out / name, highlight_sheet(items, names, width)))
    return written
