"""Evaluation inputs: ground truth of a dataset split and per-image predictions.

Boxes are ``xyxy`` in pixels of the original image (x right, y down, origin at the top-left
corner of the top-left pixel). Images are keyed by their file stem, the ``image_id`` of the
COCO-results exchange format.
"""

from __future__ import annotations

import contextlib
import gc
import json
import logging
import math
import os
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wtkit.data.coco import coco_image_ids
from wtkit.data.yolo import DataSpec, image_size, label_path, list_images, read_label_files
from wtkit.errors import DataError

log = logging.getLogger(__name__)

ProgressFn = Callable[[int, int], None]
"""``progress(done, total)`` called while a long loop runs."""


@contextlib.contextmanager
def gc_paused() -> Iterator[None]:
    """Pause Python's cyclic garbage collector while many small objects are allocated.

    Parsing a large JSON file or building hundreds of thousands of annotation dicts otherwise
    triggers repeated full collections (2-3x slower); the previous state is restored on exit.
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def _read_json(path: Path, what: str) -> object:
    """The parsed JSON of ``path``; a missing or unreadable file is a one-line DataError naming ``what``."""
    try:
        with open(path, "rb") as fh, gc_paused():
            return json.load(fh)
    except FileNotFoundError:
        raise DataError(f"{path}: {what} not found") from None
    except (OSError, ValueError) as exc:
        raise DataError(f"{path}: not a valid JSON file ({exc})") from None


def _offsets(counts: list[int] | np.ndarray) -> np.ndarray:
    return np.concatenate(([0], np.cumsum(np.asarray(counts, np.int64)))).astype(np.int64)


@dataclass(frozen=True)
class GroundTruth:
    """Labelled boxes of every image of a split, images sorted by file stem.

    Boxes of all images are stored flat; image ``i`` owns rows ``offsets[i]:offsets[i+1]``.

    Attributes:
        stems: image file stems, sorted and unique; the index of a stem is the image's index in every
            per-image array (COCO image ids: :func:`wtkit.eval.coco_protocol.image_id_array`).
        sizes: int64 [n_images, 2], (width, height) in pixels.
        boxes: float64 [n_boxes, 4] xyxy pixels (clipped to the image).
        classes: int64 [n_boxes] class indices.
        offsets: int64 [n_images + 1] row ranges per image.
        paths: per image, the image file (None when built from arrays).
    """

    stems: tuple[str, ...]
    sizes: np.ndarray
    boxes: np.ndarray
    classes: np.ndarray
    offsets: np.ndarray
    paths: tuple[Path | None, ...]

    def __post_init__(self) -> None:
        n = len(self.stems)
        if self.sizes.shape != (n, 2) or len(self.paths) != n or self.offsets.shape != (n + 1,):
            raise ValueError("GroundTruth: stems, sizes, offsets and paths must have one entry per image")
        if self.boxes.shape != (int(self.offsets[-1]), 4) or self.classes.shape != (int(self.offsets[-1]),):
            raise ValueError("GroundTruth: boxes [n, 4] and classes [n] must match offsets[-1]")
        if list(self.stems) != sorted(set(self.stems)):
            raise ValueError("GroundTruth: stems must be unique and sorted")

    @classmethod
    def from_arrays(
        cls,
        images: Iterable[tuple[str, int, int, np.ndarray, np.ndarray]],
        paths: Iterable[Path | None] | None = None,
    ) -> GroundTruth:
        """Build from ``(stem, width, height, boxes_xyxy_px [n, 4], classes [n])`` per image (any order).

        Raises:
            DataError: two images share a stem.
        """
        items = list(images)
        path_list = list(paths) if paths is not None else [None] * len(items)
        order = sorted(range(len(items)), key=lambda i: str(items[i][0]))
        stems = tuple(str(items[i][0]) for i in order)
        _check_unique(stems, [path_list[i] for i in order])
        boxes = [np.asarray(items[i][3], np.float64).reshape(-1, 4) for i in order]
        classes = [np.asarray(items[i][4], np.int64).reshape(-1) for i in order]
        return cls(
            stems=stems,
            sizes=np.array([[int(items[i][1]), int(items[i][2])] for i in order], np.int64).reshape(-1, 2),
            boxes=np.concatenate([np.zeros((0, 4)), *boxes]),
            classes=np.concatenate([np.zeros(0, np.int64), *classes]),
            offsets=_offsets([len(c) for c in classes]),
            paths=tuple(path_list[i] for i in order),
        )

    @classmethod
    def from_dataset(cls, spec: DataSpec, split: str, progress: ProgressFn | None = None) -> GroundTruth:
        """Read the labels and image sizes of ``split`` of a YOLOv5-format dataset.

        Args:
            spec: the parsed ``data.yaml``.
            split: ``train``, ``val`` or ``test``.
            progress: called as ``progress(done, total)`` every 256 images.

        Raises:
            DataError: a missing split, a malformed label line (``file:line``), an unreadable image,
                or the same image listed twice.

        Image ids are the file stems (YOLOv5's convention, what prediction files refer to). When the
        split joins folders whose stems repeat (for example two ``gen-data`` datasets, both numbered
        from 000000), every image of the split is identified by its path relative to the dataset
        root instead, without the suffix (``close/images/val/000113``).
        """
        paths = list_images(spec, split)
        sizes_list = []
        for k, p in enumerate(paths):
            sizes_list.append(image_size(p))
            if progress is not None and (k % 256 == 255 or k == len(paths) - 1):
                progress(k + 1, len(paths))
        labels = read_label_files([label_path(p) for p in paths], spec.nc)
        ids = image_ids(paths, spec.root)
        items = [(s, w, h, lb) for s, (w, h), lb in zip(ids, sizes_list, labels, strict=True)]
        order = sorted(range(len(items)), key=lambda i: items[i][0])
        stems = tuple(items[i][0] for i in order)
        _check_unique(stems, [paths[i] for i in order])
        lb = np.concatenate([np.zeros((0, 5)), *(items[i][3] for i in order)])
        counts = [len(items[i][3]) for i in order]
        sizes = np.array([items[i][1:3] for i in order], np.int64).reshape(-1, 2)
        w = np.repeat(sizes[:, 0], counts).astype(np.float64)
        h = np.repeat(sizes[:, 1], counts).astype(np.float64)
        cx, cy, bw, bh = lb[:, 1], lb[:, 2], lb[:, 3], lb[:, 4]
        boxes = np.stack([(cx - bw / 2) * w, (cy - bh / 2) * h, (cx + bw / 2) * w, (cy + bh / 2) * h], axis=1)
        np.clip(boxes[:, 0::2], 0, w[:, None], out=boxes[:, 0::2])
        np.clip(boxes[:, 1::2], 0, h[:, None], out=boxes[:, 1::2])
        return cls(
            stems=stems,
            sizes=sizes,
            boxes=boxes,
            classes=lb[:, 0].astype(np.int64),
            offsets=_offsets(counts),
            paths=tuple(paths[i] for i in order),
        )

    def __len__(self) -> int:
        return len(self.stems)

    @property
    def num_instances(self) -> int:
        """Total number of labelled boxes."""
        return len(self.classes)

    @property
    def image_index(self) -> np.ndarray:
        """int64 [n_boxes]: the image each box belongs to."""
        return np.repeat(np.arange(len(self.stems), dtype=np.int64), np.diff(self.offsets))

    def image(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Boxes [n, 4] xyxy px and classes [n] of image ``i`` (views)."""
        a, b = self.offsets[i], self.offsets[i + 1]
        return self.boxes[a:b], self.classes[a:b]

    def index(self) -> dict[str, int]:
        """Stem → image index."""
        return {s: i for i, s in enumerate(self.stems)}


def image_ids(paths: Sequence[str | os.PathLike], root: str | os.PathLike | None = None) -> list[str]:
    """Image ids of a split: the file stems, or, when two stems are equal, every path relative to
    ``root`` (default: the images' common folder) without the suffix."""
    paths = [Path(p) for p in paths]
    stems = [p.stem for p in paths]
    if len(set(stems)) == len(stems):
        return stems
    if root is None:
        root = os.path.commonpath([str(p.parent) for p in paths])
    root = Path(root)
    out = []
    for p in paths:
        q = p.with_suffix("")
        try:
            q = q.relative_to(root)
        except ValueError:  # a folder outside the root: its absolute path
            pass
        out.append(q.as_posix())
    return out


def _check_unique(stems: list[str] | tuple[str, ...], paths: list) -> None:
    seen: dict[str, object] = {}
    for s, p in zip(stems, paths, strict=True):
        if s in seen:
            a, b = seen[s] or s, p or s
            raise DataError(f"two images have the id '{s}' ({a}, {b}); each image must be listed once")
        seen[s] = p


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
    data = _read_json(path, "COCO file")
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
        data = _read_json(path, "predictions file")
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
