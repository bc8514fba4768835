"""Ground truth of a dataset split: the labelled boxes of every image, keyed by image id.

Boxes are ``xyxy`` in pixels of the original image (x right, y down, origin at the top-left
corner of the top-left pixel). Images are keyed by their file stem, the ``image_id`` of the
COCO-results exchange format.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wtkit.data.yolo import DataSpec, label_path, list_images, read_label_files
from wtkit.errors import DataError
from wtkit.imagefile import image_size

ProgressFn = Callable[[int, int], None]
"""``progress(done, total)`` called while a long loop runs."""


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
