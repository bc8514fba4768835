"""Ground truth from a COCO instances JSON (``wtkit eval --map --data file.json``): what a
labelling tool exports, without YOLO label files.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wtkit.errors import DataError
from wtkit.eval.ground_truth import GroundTruth
from wtkit.eval.json_files import read_json

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CocoSpec:
    """A COCO instances file used as the dataset (``wtkit eval --map --data file.json``).

    Attributes:
        yaml_path: the JSON file (named as :class:`~wtkit.data.yolo.DataSpec`'s field, so reports
            name the ground-truth file whichever kind it is).
        names: category names in increasing category-id order; class index = position (ids
            0, 1, 2 stay 0, 1, 2; a labelling tool's 1, 2, 3 become 0, 1, 2).
        category_ids: the COCO category id of each class index.
    """

    yaml_path: Path
    names: tuple[str, ...]
    category_ids: tuple[int, ...]

    @property
    def nc(self) -> int:
        return len(self.names)


def _coco_image_path(json_path: Path, file_name: str) -> Path | None:
    """Where an image of a COCO file is: ``file_name`` relative to the file's folder, its parent,
    ``<parent>/images``, or (``instances_<split>.json``) ``<parent>/images/<split>``."""
    here = json_path.parent
    candidates = [here / file_name, here.parent / file_name, here.parent / "images" / file_name]
    stem = json_path.stem
    if stem.startswith("instances_"):
        candidates.append(here.parent / "images" / stem[len("instances_") :] / file_name)
    return next((p for p in candidates if p.is_file()), None)


def ground_truth_from_coco(path: str | os.PathLike, need_images: bool = False) -> tuple[GroundTruth, CocoSpec]:
    """Ground truth from a COCO instances JSON (what a labelling tool exports), without YOLO labels.

    Images are identified by their file stem (the predictions exchange format); ``width`` and
    ``height`` come from the file; image files are looked up as :func:`_coco_image_path` says
    (``paths`` is None for those not found: scoring a predictions file needs no images;
    ``need_images`` makes a missing one an error). Crowd annotations (``iscrowd`` 1) are left out
    with a warning.

    Raises:
        DataError: unreadable JSON, a missing key, an unknown category or image id, a bad bbox,
            an image not found (with ``need_images``).
    """
    path = Path(path)
    data = read_json(path, "COCO file")
    if not isinstance(data, Mapping) or not all(isinstance(data.get(k), list) for k in ("images", "categories")):
        raise DataError(f"{path}: not a COCO instances file (expected 'images' and 'categories' lists)")
    try:
        cats = sorted(data["categories"], key=lambda c: int(c["id"]))
        cat_index = {int(c["id"]): k for k, c in enumerate(cats)}
        names = tuple(str(c["name"]) for c in cats)
        images = {int(im["id"]): (str(im["file_name"]), int(im["width"]), int(im["height"])) for im in data["images"]}
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{path}: malformed 'categories' or 'images' entry ({exc!r} missing or invalid)") from None
    if not names:
        raise DataError(f"{path}: no categories")
    boxes: dict[int, list[list[float]]] = {i: [] for i in images}
    classes: dict[int, list[int]] = {i: [] for i in images}
    crowd = 0
    for k, ann in enumerate(data.get("annotations", [])):
        try:
            image_id, cat, (x, y, w, h) = int(ann["image_id"]), int(ann["category_id"]), ann["bbox"]
            x, y, w, h = float(x), float(y), float(w), float(h)
        except (KeyError, TypeError, ValueError):
            raise DataError(f"{path}: annotation {k}: expected image_id, category_id and bbox [x, y, w, h]") from None
        if image_id not in images:
            raise DataError(f"{path}: annotation {k}: image_id {image_id} is not in 'images'")
        if cat not in cat_index:
            raise DataError(f"{path}: annotation {k}: category_id {cat} is not in 'categories'")
        if not all(math.isfinite(v) for v in (x, y, w, h)) or w < 0 or h < 0:
            raise DataError(f"{path}: annotation {k}: bad bbox {ann['bbox']!r}")
        if ann.get("iscrowd", 0):
            crowd += 1
            continue
        boxes[image_id].append([x, y, x + w, y + h])
        classes[image_id].append(cat_index[cat])
    if crowd:
        log.warning("%s: %d crowd annotations (iscrowd 1) left out", path.name, crowd)
    items, paths = [], []
    for image_id, (file_name, width, height) in images.items():
        b = np.asarray(boxes[image_id], np.float64).reshape(-1, 4)
        np.clip(b[:, 0::2], 0, width, out=b[:, 0::2])
        np.clip(b[:, 1::2], 0, height, out=b[:, 1::2])
        items.append((Path(file_name).stem, width, height, b, np.asarray(classes[image_id], np.int64)))
        found = _coco_image_path(path, file_name)
        if found is None and need_images:
            raise DataError(
                f"{path}: image {file_name} not found (looked in {path.parent}, {path.parent.parent} "
                f"and {path.parent.parent / 'images'})"
            )
        paths.append(found)
    gt = GroundTruth.from_arrays(items, paths)
    return gt, CocoSpec(path.resolve(), names, tuple(int(c["id"]) for c in cats))
