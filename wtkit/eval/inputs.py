"""Evaluation inputs: ground truth of a dataset split and per-image predictions, in one import.

Boxes are ``xyxy`` in pixels of the original image (x right, y down, origin at the top-left
corner of the top-left pixel). Images are keyed by their file stem, the ``image_id`` of the
COCO-results exchange format.

- :mod:`wtkit.eval.ground_truth`: :class:`GroundTruth` of a YOLOv5-format split, :func:`image_ids`;
- :mod:`wtkit.eval.coco_ground_truth`: :class:`CocoSpec`, :func:`ground_truth_from_coco` (a COCO
  instances file as the dataset);
- :mod:`wtkit.eval.predictions`: :class:`Predictions` (COCO-results JSON in and out);
- :func:`load_ground_truth`: the ground truth ``wtkit eval --map --data`` scores, either kind.
"""

from __future__ import annotations

import os
from pathlib import Path

from wtkit.data.yolo import DataSpec
from wtkit.eval.coco_ground_truth import CocoSpec, ground_truth_from_coco
from wtkit.eval.ground_truth import GroundTruth, ProgressFn, image_ids
from wtkit.eval.json_files import gc_paused
from wtkit.eval.predictions import Predictions


def load_ground_truth(
    data: str | os.PathLike, split: str, progress: ProgressFn | None = None, need_images: bool = False
) -> tuple[GroundTruth, DataSpec | CocoSpec]:
    """The ground truth ``wtkit eval --map --data`` scores: a split of a YOLOv5 ``data.yaml``, or a
    COCO instances ``.json`` (the whole file; ``split`` does not apply)."""
    from wtkit.data.yolo import load_data_yaml

    if Path(data).suffix.lower() == ".json":
        return ground_truth_from_coco(data, need_images=need_images)
    spec = load_data_yaml(data)
    return GroundTruth.from_dataset(spec, split, progress=progress), spec


__all__ = [
    "CocoSpec",
    "GroundTruth",
    "Predictions",
    "ProgressFn",
    "gc_paused",
    "ground_truth_from_coco",
    "image_ids",
    "load_ground_truth",
]
