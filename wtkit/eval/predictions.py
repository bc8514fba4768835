"""Predictions of a detector on a split, aligned with its :class:`~wtkit.eval.ground_truth.GroundTruth`,
read from (and written as) the COCO-results exchange format.

Boxes are ``xyxy`` in pixels of the original image; images are keyed by their file stem.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wtkit.data.coco import coco_image_ids
from wtkit.errors import DataError
from wtkit.eval.ground_truth import GroundTruth
from wtkit.eval.json_files import read_json

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Predictions:
    """Detections of every image, aligned with a :class:`GroundTruth` (same image order).

    Stored flat like :class:`GroundTruth`: image ``i`` owns rows ``offsets[i]:offsets[i+1]``,
    sorted by confidence, highest first (ties keep their input order).

    Attributes:
        boxes: float64 [n, 4] xyxy pixels.
        conf: float64 [n] scores.
        classes: int64 [n] class indices.
        offsets: int64 [n_images + 1].
        dropped: number of input predictions whose image is not in the split (not scored).
    """

    boxes: np.ndarray
    conf: np.ndarray
    classes: np.ndarray
    offsets: np.ndarray
    dropped: int = 0

    def __post_init__(self) -> None:
        n = int(self.offsets[-1])
        if self.boxes.shape != (n, 4) or self.conf.shape != (n,) or self.classes.shape != (n,):
            raise ValueError("Predictions: boxes [n, 4], conf [n] and classes [n] must match offsets[-1]")

    @property
    def num_images(self) -> int:
        """Number of images covered (with or without detections)."""
        return len(self.offsets) - 1

    @property
    def num_predictions(self) -> int:
        """Total number of scored detections."""
        return len(self.conf)

    @property
    def image_index(self) -> np.ndarray:
        """int64 [n]: the image each detection belongs to."""
        return np.repeat(np.arange(self.num_images, dtype=np.int64), np.diff(self.offsets))

    def image(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Boxes [n, 4] xyxy px, conf [n] and classes [n] of image ``i`` (views)."""
        a, b = self.offsets[i], self.offsets[i + 1]
        return self.boxes[a:b], self.conf[a:b], self.classes[a:b]

    @classmethod
    def from_flat(
        cls,
        image_idx: np.ndarray,
        boxes: np.ndarray,
        conf: np.ndarray,
        classes: np.ndarray,
        n_images: int,
        dropped: int = 0,
    ) -> Predictions:
        """Build from flat arrays in any order: ``image_idx`` [n] (0..n_images-1), xyxy [n, 4], conf, classes."""
        image_idx = np.asarray(image_idx, np.int64).reshape(-1)
        conf = np.asarray(conf, np.float64).reshape(-1)
        order = np.lexsort((-conf, image_idx))  # by image, then score descending, stable
        return cls(
            boxes=np.asarray(boxes, np.float64).reshape(-1, 4)[order],
            conf=conf[order],
            classes=np.asarray(classes, np.int64).reshape(-1)[order],
            offsets=np.searchsorted(image_idx[order], np.arange(n_images + 1)).astype(np.int64),
            dropped=dropped,
        )

    @classmethod
    def from_list(cls, gt: GroundTruth, per_image: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> Predictions:
        """Build from one ``(xyxy [n, 4] px, conf [n], cls [n])`` per image of ``gt``, in ``gt`` order."""
        if len(per_image) != len(gt):
            raise ValueError(f"Predictions.from_list: {len(per_image)} entries for {len(gt)} images")
        counts = [len(np.asarray(c).reshape(-1)) for _b, c, _k in per_image]
        return cls.from_flat(
            np.repeat(np.arange(len(gt)), counts),
            np.concatenate([np.zeros((0, 4)), *(np.asarray(b, np.float64).reshape(-1, 4) for b, _c, _k in per_image)]),
            np.concatenate([np.zeros(0), *(np.asarray(c, np.float64).reshape(-1) for _b, c, _k in per_image)]),
            np.concatenate([np.zeros(0, np.int64), *(np.asarray(k, np.int64).reshape(-1) for _b, _c, k in per_image)]),
            len(gt),
        )

    @classmethod
    def from_arrays(
        cls, gt: GroundTruth, per_image: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray]]
    ) -> Predictions:
        """Build from ``{stem: (xyxy [n, 4] px, conf [n], cls [n])}``; images not listed have none.

        Raises:
            DataError: a stem that is not an image of ``gt``.
        """
        index = gt.index()
        unknown = [s for s in per_image if s not in index]
        if unknown:
            raise DataError(f"predictions for {len(unknown)} image(s) not in the split, e.g. '{unknown[0]}'")
        empty = (np.zeros((0, 4)), np.zeros(0), np.zeros(0, np.int64))
        return cls.from_list(gt, [per_image.get(s, empty) for s in gt.stems])

    @classmethod
    def from_coco_json(cls, path: str | os.PathLike, gt: GroundTruth, nc: int, strict: bool = False) -> Predictions:
        """Read a COCO-results JSON file: ``[{"image_id", "category_id", "bbox": [x, y, w, h], "score"}]``.

        ``image_id`` is the image file stem; an integer ``n`` means the stem ``str(n)``, or, when no
        such stem exists, the one numeric stem equal to ``n`` (``000003`` for 3, as YOLOv5 writes
        ids). In a split whose folders repeat stems the ids are root-relative paths (see
        :meth:`GroundTruth.from_dataset`). ``category_id`` is the class index. ``bbox`` is in
        pixels of the original image.

        Args:
            path: the JSON file.
            gt: the split the predictions belong to.
            nc: number of classes.
            strict: refuse predictions for images not in the split instead of dropping them.

        Raises:
            DataError: unreadable JSON, a malformed entry, a category outside ``0..nc-1``, or (with
                ``strict``) an image that is not in the split.
        """
        path = Path(path)
        data = read_json(path, "predictions file")
        return cls.from_coco_results(data, gt, nc, strict=strict, source=str(path))

    @classmethod
    def from_coco_results(
        cls, data: object, gt: GroundTruth, nc: int, strict: bool = False, source: str = "predictions"
    ) -> Predictions:
        """Like :meth:`from_coco_json` for an already parsed list of result dicts."""
        if not isinstance(data, list):
            raise DataError(f"{source}: expected a JSON list of detections, got {type(data).__name__}")
        n = len(data)
        try:
            img_ids = [d["image_id"] for d in data]
            cats = [d["category_id"] for d in data]
            raw_scores = [d["score"] for d in data]
            if not all(type(v) in (int, float) for v in raw_scores):  # no strings or booleans
                raise ValueError("score")
            scores = np.array(raw_scores, np.float64).reshape(n)
            bbox = np.array([d["bbox"] for d in data], np.float64).reshape(n, 4)
        except (TypeError, KeyError, ValueError):
            raise DataError(_first_bad_entry(data, source)) from None
        finite = np.isfinite(scores) & np.isfinite(bbox).all(1)
        if not finite.all():
            raise DataError(f"{source}: entry {int(np.flatnonzero(~finite)[0])}: non-finite score or bbox")
        if (bbox[:, 2:] < 0).any():
            bad = int(np.flatnonzero((bbox[:, 2:] < 0).any(1))[0])
            raise DataError(f"{source}: entry {bad}: bbox width and height must be >= 0, got {data[bad]['bbox']}")
        cls_arr = _category_array(cats, nc, source)
        img_idx = _image_indices(img_ids, gt, source)
        unknown = img_idx < 0
        dropped = int(unknown.sum())
        if dropped:
            example = img_ids[int(np.flatnonzero(unknown)[0])]
            msg = f"{source}: {dropped} prediction(s) for images not in the split (e.g. image_id {example!r})"
            if strict:
                raise DataError(msg)
            log.warning("%s were dropped", msg)
            keep = ~unknown
            img_idx, scores, bbox, cls_arr = img_idx[keep], scores[keep], bbox[keep], cls_arr[keep]
        bbox[:, 2:] += bbox[:, :2]
        return cls.from_flat(img_idx, bbox, scores, cls_arr, len(gt), dropped=dropped)

    def to_coco_results(self, gt: GroundTruth) -> list[dict]:
        """COCO-results dicts (image_id, category_id = class index, bbox xywh px, score).

        ``image_id`` is the file stem as an integer when every stem of the split is a number (the
        ids of gen-data's ``instances_<split>.json``, so pycocotools reads the file unchanged; see
        :func:`wtkit.data.coco.coco_image_ids`), else the stem. Values keep full float64
        precision, so a saved file re-scores to the same numbers (rounding scores would merge
        distinct low confidences into ties and change the ranking).
        """
        ids = coco_image_ids(gt.stems) or list(gt.stems)
        stems = np.asarray(ids, dtype=object)[self.image_index].tolist()
        xywh = np.concatenate([self.boxes[:, :2], self.boxes[:, 2:] - self.boxes[:, :2]], axis=1).tolist()
        return [
            {"image_id": s, "category_id": c, "bbox": b, "score": sc}
            for s, c, b, sc in zip(stems, self.classes.tolist(), xywh, self.conf.tolist(), strict=True)
        ]


def _first_bad_entry(data: list, source: str) -> str:
    for i, d in enumerate(data):
        if not isinstance(d, Mapping):
            return f"{source}: entry {i}: expected an object, got {d!r}"
        for key in ("image_id", "category_id", "bbox", "score"):
            if key not in d:
                return f"{source}: entry {i}: missing key '{key}'"
        bb = d["bbox"]
        if not isinstance(bb, list) or len(bb) != 4 or not all(_is_number(v) for v in bb):
            return f"{source}: entry {i}: 'bbox' must be [x, y, w, h] numbers, got {bb!r}"
        if not _is_number(d["score"]):
            return f"{source}: entry {i}: 'score' must be a number, got {d['score']!r}"
    return f"{source}: malformed detections"


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _category_array(cats: list, nc: int, source: str) -> np.ndarray:
    try:
        if not all(type(c) in (int, float) for c in cats):  # no strings or booleans
            raise TypeError("category_id")
        arr = np.array(cats, np.float64).reshape(len(cats))
    except (TypeError, ValueError):
        bad = next(i for i, c in enumerate(cats) if not _is_number(c))
        raise DataError(f"{source}: entry {bad}: category_id must be a class index, got {cats[bad]!r}") from None
    ok = (arr >= 0) & (arr < nc) & (arr == np.floor(arr))
    if not ok.all():
        bad = int(np.flatnonzero(~ok)[0])
        raise DataError(
            f"{source}: entry {bad}: category_id {cats[bad]!r} out of range (expected a class index 0..{nc - 1})"
        )
    return arr.astype(np.int64)


def _image_indices(img_ids: list, gt: GroundTruth, source: str) -> np.ndarray:
    """Map each ``image_id`` to the image index in ``gt`` (-1 when not in the split)."""
    index = gt.index()
    try:  # the common case: every id is the stem of an image of the split
        return np.array([index[i] for i in img_ids], np.int64).reshape(len(img_ids))
    except (KeyError, TypeError):
        pass
    numeric: dict[int, int] = {}
    ambiguous: set[int] = set()
    for s, i in index.items():
        if s.isdigit():
            v = int(s)
            if v in numeric:
                ambiguous.add(v)
            numeric[v] = i
    cache: dict[tuple[type, object], int] = {}
    out = np.empty(len(img_ids), np.int64)
    for k, iid in enumerate(img_ids):
        key = (type(iid), iid) if isinstance(iid, (str, int, float)) else None
        hit = cache.get(key) if key is not None else None
        if hit is None:
            hit = _resolve_id(iid, index, numeric, ambiguous, source, k)
            if key is not None:
                cache[key] = hit
        out[k] = hit
    return out


def _resolve_id(iid: object, index: dict, numeric: dict, ambiguous: set, source: str, k: int) -> int:
    if isinstance(iid, str):
        return index.get(iid, -1)
    if isinstance(iid, bool) or not isinstance(iid, (int, float)):
        raise DataError(f"{source}: entry {k}: image_id must be an image file stem, got {iid!r}")
    if isinstance(iid, float):
        if not (math.isfinite(iid) and iid.is_integer()):
            raise DataError(f"{source}: entry {k}: image_id must be an image file stem, got {iid!r}")
        iid = int(iid)
    hit = index.get(str(iid))
    if hit is not None:
        return hit
    if iid in ambiguous:
        raise DataError(f"{source}: entry {k}: image_id {iid} matches several numeric file stems")
    return numeric.get(iid, -1)
