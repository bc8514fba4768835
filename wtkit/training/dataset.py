"""A torch ``Dataset`` over any YOLOv5-format split, with the training augmentations.

Training samples (``augment=True``) are mosaics of 4 images (probability ``hyp.mosaic``) or single
letterboxed images, then a random affine warp, albumentations, HSV and flips. Validation samples
are letterboxed into per-batch "rect" shapes (multiples of the stride, aspect ratio kept), with
the image loading and letterbox of :mod:`wtkit.detect.rect` (what ``wtkit eval --map --weights`` runs).

A sample's randomness comes from ``numpy.random.default_rng([seed, epoch, index])``, so it does not
depend on worker processes, batch order or resuming. Images and labels are checked once and the
result is cached beside the labels (``labels/<split>.wtkit-cache.json``); corrupt images (also
JPEGs cut short, which OpenCV would decode with grey rows) and label files are left out, counted
and named, never fatal; images without a label file are kept as background and named too.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import torch

from wtkit.data.yolo import label_path, read_labels
from wtkit.detect.boxes import LetterboxInfo, xywhn_to_xyxy, xyxy_to_xywhn
from wtkit.detect.rect import letterbox_rect, read_rgb_long_side, rect_batch_shapes, to_chw_tensor
from wtkit.errors import DataError
from wtkit.fsio import atomic_open, atomic_write_json
from wtkit.imagefile import check_image_complete
from wtkit.training import augment as aug
from wtkit.training.hyp import Hyp

logger = logging.getLogger(__name__)

CACHE_VERSION = 2  # 2: truncated JPEG/PNG files are corrupt
ISSUE_EXAMPLES = 5
"""How many file names :meth:`ScanResult.issues` lists per kind of problem."""


@dataclass
class ScanResult:
    """The outcome of checking a split's images and labels.

    Attributes:
        images: usable image paths.
        labels: per usable image, float32 [n, 5] ``class, cx, cy, w, h`` (normalised).
        sizes: per usable image, (width, height) in pixels.
        corrupt: ``"path: reason"`` for each image left out.
        missing_labels: images without a label file (kept, as background images).
        empty_labels: images whose label file has no rows (kept).
        unlabelled: the usable images without a label file.
        missing_label_dirs: label folders expected for the split's images that do not exist.
        listed: images given to the scan (usable or not).
    """

    images: list[Path]
    labels: list[np.ndarray]
    sizes: list[tuple[int, int]]
    corrupt: list[str] = field(default_factory=list)
    missing_labels: int = 0
    empty_labels: int = 0
    unlabelled: list[Path] = field(default_factory=list)
    missing_label_dirs: list[Path] = field(default_factory=list)
    listed: int = 0

    @property
    def no_label_files(self) -> bool:
        """Not one usable image has a label file (a missing ``labels/`` folder, most likely)."""
        return bool(self.images) and self.missing_labels == len(self.images)

    def summary(self) -> str:
        """One line: counts of images, boxes, background and corrupt files."""
        boxes = sum(len(lb) for lb in self.labels)
        return (
            f"{len(self.images)} images, {boxes} boxes, {self.missing_labels} without label file, "
            f"{self.empty_labels} empty, {len(self.corrupt)} corrupt skipped"
        )

    def issues(self, limit: int = ISSUE_EXAMPLES) -> dict:
        """The problems found, as plain data (JSON-ready): counts and the first ``limit`` names.

        Keys: ``images`` (usable), ``listed``, ``corrupt`` (count), ``corrupt_examples``
        (``"path: reason"``), ``missing_labels`` (count), ``missing_label_examples`` (image paths),
        ``no_label_files`` (bool), ``missing_label_dirs`` (folder paths).
        """
        return {
            "images": len(self.images),
            "listed": self.listed,
            "corrupt": len(self.corrupt),
            "corrupt_examples": self.corrupt[:limit],
            "missing_labels": self.missing_labels,
            "missing_label_examples": [os.fspath(p) for p in self.unlabelled[:limit]],
            "no_label_files": self.no_label_files,
            "missing_label_dirs": [os.fspath(p) for p in self.missing_label_dirs],
        }


def issue_lines(split: str, issues: dict, examples: int = 3) -> list[str]:
    """Plain-text lines about the problems of :meth:`ScanResult.issues` (none when there are none)."""
    lines = []
    n = issues["images"]
    if issues["corrupt"]:
        shown = "; ".join(issues["corrupt_examples"][:examples])
        more = f" (+{issues['corrupt'] - examples} more)" if issues["corrupt"] > examples else ""
        lines.append(f"{split}: {issues['corrupt']} of {issues['listed']} images left out as unreadable: {shown}{more}")
    if issues["no_label_files"]:
        where = ", ".join(f"{d} not found" for d in issues["missing_label_dirs"]) or "no .txt beside any image"
        lines.append(f"{split}: no label file for any of the {n} images ({where}): every image counts as background")
    elif issues["missing_labels"]:
        shown = ", ".join(Path(p).name for p in issues["missing_label_examples"][:examples])
        more = ", ..." if issues["missing_labels"] > examples else ""
        count = issues["missing_labels"]
        lines.append(f"{split}: {count} of {n} images have no label file (background): {shown}{more}")
    return lines


def require_labels(scan: ScanResult, split: str) -> None:
    """Refuse a split in which not one image has a label file (nothing to learn from).

    Background images without a label file are fine, but when no image has one the labels are
    missing (a ``labels/`` folder not copied, a different layout), as YOLOv5's "No labels found".

    Raises:
        DataError: naming the label file expected for the first image.
    """
    if scan.no_label_files:
        missing = " (folder not found)" if scan.missing_label_dirs else ""
        raise DataError(
            f"{split}: no label file for any of the {len(scan.images)} images (expected e.g. "
            f"{label_path(scan.images[0])}{missing}); training needs labels"
        )


def _check_one(image: Path, nc: int) -> dict:
    lbl = label_path(image)
    entry: dict = {"missing": not lbl.exists()}
    try:
        check_image_complete(image)
        arr = cv2.imread(os.fspath(image), cv2.IMREAD_COLOR)
        if arr is None or arr.size == 0:
            raise DataError(f"{image}: not a readable image")
        entry["size"] = [int(arr.shape[1]), int(arr.shape[0])]
        entry["labels"] = read_labels(lbl, nc).tolist()
    except DataError as exc:
        entry["error"] = str(exc)
    return entry


def _fingerprint(images: Sequence[Path], nc: int) -> str:
    h = hashlib.sha1(f"v{CACHE_VERSION} nc{nc}".encode())
    for img in images:
        for p in (img, label_path(img)):
            try:
                st = os.stat(p)
                h.update(f"{p}|{st.st_size}|{st.st_mtime_ns}\n".encode())
            except OSError:
                h.update(f"{p}|-\n".encode())
    return h.hexdigest()


def scan_split(images: Sequence[Path], nc: int, cache_path: Path | None = None, workers: int = 2) -> ScanResult:
    """Check every image (decodable) and label file (valid rows), using a cache when it is current.

    Args:
        images: the split's image paths.
        nc: number of classes (labels with other class ids are corrupt).
        cache_path: JSON cache file; reused when the files' sizes and mtimes are unchanged, rewritten
            otherwise (a read-only folder only costs a warning; a folder that does not exist, such as
            a missing ``labels/``, is not created).
        workers: threads for decoding.

    Logs a warning naming the first corrupt files (the callers report missing labels).

    Raises:
        DataError: no usable image is left.
    """
    images = [Path(p) for p in images]
    key = _fingerprint(images, nc)
    entries: list[dict] | None = None
    if cache_path is not None and cache_path.is_file():
        try:
            cached = json.loads(cache_path.read_text(encoding="utf-8"))
            if cached.get("version") == CACHE_VERSION and cached.get("hash") == key:
                entries = cached["entries"]
        except (OSError, ValueError, KeyError):
            entries = None
    if entries is None:
        with ThreadPoolExecutor(max(1, workers)) as pool:
            entries = list(pool.map(lambda p: _check_one(p, nc), images))
        if cache_path is not None and cache_path.parent.is_dir():
            try:
                atomic_write_json(cache_path, {"version": CACHE_VERSION, "hash": key, "entries": entries}, indent=None)
            except OSError as exc:
                logger.warning("cannot write label cache %s (%s)", cache_path, exc.strerror)
    result = ScanResult(images=[], labels=[], sizes=[], listed=len(images))
    for img, e in zip(images, entries, strict=True):
        if "error" in e:
            result.corrupt.append(e["error"])
            continue
        lb = np.asarray(e["labels"], np.float32).reshape(-1, 5)
        result.images.append(img)
        result.labels.append(lb)
        result.sizes.append((int(e["size"][0]), int(e["size"][1])))
        result.missing_labels += bool(e["missing"])
        result.empty_labels += (not e["missing"]) and len(lb) == 0
        if e["missing"]:
            result.unlabelled.append(img)
    label_dirs = dict.fromkeys(label_path(p).parent for p in result.unlabelled)
    result.missing_label_dirs = [d for d in label_dirs if not d.is_dir()]
    for msg in result.corrupt[:10]:
        logger.warning("skipped: %s", msg)
    if len(result.corrupt) > 10:
        logger.warning("skipped %d more corrupt files", len(result.corrupt) - 10)
    if not result.images:
        where = images[0].parent if images else "split"
        raise DataError(f"{where}: no usable images ({len(result.corrupt)} corrupt, {len(images)} listed)")
    if result.no_label_files:
        where = ", ".join(f"{d} (not found)" for d in result.missing_label_dirs) or label_path(result.images[0]).parent
        logger.info("no label files for any of the %d images (expected e.g. %s; looked in %s): every image "
                    "counts as background", len(result.images), label_path(result.images[0]), where)
    elif result.missing_labels:
        logger.info("%d of %d images have no label file (background), e.g. %s", result.missing_labels,
                    len(result.images), result.unlabelled[0])
    return result


@dataclass(frozen=True)
class SampleInfo(LetterboxInfo):
    """Where a sample came from and how it maps back to the original image: a
    :class:`~wtkit.detect.boxes.LetterboxInfo` from the image file (``shape``) to the sample, so
    ``letterboxed = original · ratio + pad`` per axis (x, y) and
    :func:`~wtkit.detect.boxes.scale_boxes` maps boxes back. A mosaic maps to no single image:
    its ratio is 1 and its pad 0.
    """

    path: str

    @property
    def size(self) -> tuple[int, int]:
        """The original image's (width, height)."""
        return self.shape[1], self.shape[0]


class YoloDataset:
    """Torch-style map dataset of (image, targets, info) samples.

    Args:
        images: image paths (as :func:`wtkit.data.yolo.list_images` lists them).
        nc: number of classes.
        imgsz: training/validation size in pixels (a multiple of ``stride``).
        hyp: augmentation hyperparameters (used when ``augment``).
        augment: training augmentation (mosaic, affine, albumentations, HSV, flips).
        rect: per-batch rectangular shapes (validation); needs ``batch_size``.
        batch_size: for ``rect`` shapes.
        stride: the model's largest stride.
        seed: base seed of the per-sample generators.
        cache: ``None``, ``"ram"`` (resized images held in memory) or ``"disk"`` (resized ``.npy``
            files beside the images).
        cache_path: label cache file (default ``<labels folder>.wtkit-cache.json``).
        workers: threads for scanning and caching.
        scan: the split's files already checked (their labels and sizes): no scan and no label
            cache (evaluation, which reads its ground truth itself).
        strict: an image that fails to load raises instead of being replaced by another one.

    Samples are ``(image uint8 [3, H, W] RGB, targets float32 [n, 6] = 0, class, cx, cy, w, h
    normalised, SampleInfo)``. :meth:`set_epoch` changes the augmentation draw.
    """

    def __init__(
        self,
        images: Sequence[Path],
        nc: int,
        imgsz: int = 640,
        hyp: Hyp | None = None,
        augment: bool = False,
        rect: bool = False,
        batch_size: int = 16,
        stride: int = 32,
        seed: int = 0,
        cache: str | None = None,
        cache_path: Path | None = None,
        workers: int = 2,
        scan: ScanResult | None = None,
        strict: bool = False,
    ) -> None:
        self.imgsz, self.augment, self.rect, self.stride, self.seed = imgsz, augment, rect, stride, seed
        self.hyp = hyp or Hyp()
        self.epoch = 0
        self.mosaic = augment and self.hyp.mosaic > 0
        self.strict = strict
        if scan is None:
            if cache_path is None and images:
                lbl_dir = label_path(images[0]).parent
                cache_path = lbl_dir.with_name(lbl_dir.name + ".wtkit-cache.json")
            scan = scan_split(images, nc, cache_path, workers)
        self.scan = scan
        self.images, self.labels, self.sizes = self.scan.images, self.scan.labels, self.scan.sizes
        self.shapes: np.ndarray | None = None
        if rect:
            order, self.shapes = rect_batch_shapes(self.sizes, batch_size, imgsz, stride)
            self.images = [self.images[i] for i in order]
            self.labels = [self.labels[i] for i in order]
            self.sizes = [self.sizes[i] for i in order]
        self.albumentations = aug.Albumentations(self.hyp) if augment else None
        self.cache = cache
        self._ram: list[np.ndarray | None] = [None] * len(self.images)
        if cache == "ram":
            with ThreadPoolExecutor(max(1, workers)) as pool:
                self._ram = list(pool.map(self._read_resized, range(len(self.images))))
        elif cache == "disk":
            with ThreadPoolExecutor(max(1, workers)) as pool:
                list(pool.map(self._ensure_npy, range(len(self.images))))
        elif cache is not None:
            raise ValueError(f"cache must be None, 'ram' or 'disk', got {cache!r}")

    def __len__(self) -> int:
        return len(self.images)

    def set_epoch(self, epoch: int, mosaic: bool | None = None) -> None:
        """Select the epoch's augmentation draw; ``mosaic=False`` turns mosaic off (last epochs)."""
        self.epoch = epoch
        if mosaic is not None:
            self.mosaic = mosaic and self.augment and self.hyp.mosaic > 0

    # -- image loading ---------------------------------------------------------------------

    def _npy_path(self, i: int) -> Path:
        return self.images[i].with_suffix(f".{self.imgsz}.npy")

    def _read_resized(self, i: int) -> np.ndarray:
        return read_rgb_long_side(self.images[i], self.imgsz, self.augment)

    def _ensure_npy(self, i: int) -> None:
        p = self._npy_path(i)
        if not p.exists():
            arr = self._read_resized(i)
            with atomic_open(p, fsync=False) as fh:
                np.save(fh, arr)

    def load_image(self, i: int) -> np.ndarray:
        """Image ``i`` in RGB with its long side resized to ``imgsz``."""
        cached = self._ram[i]
        if cached is not None:
            return cached
        if self.cache == "disk":
            return np.load(self._npy_path(i))
        return self._read_resized(i)

    def _pixel_boxes(self, i: int, w: int, h: int, padw: float = 0.0, padh: float = 0.0):
        lb = self.labels[i]
        return xywhn_to_xyxy(lb[:, 1:5], w, h, padw, padh), lb[:, 0].copy()

    # -- samples ---------------------------------------------------------------------------

    def _load_mosaic(self, index: int, rng: np.random.Generator):
        others = rng.integers(0, len(self), 3)
        idx = [index, *others.tolist()]
        images, boxes, classes = [], [], []
        for i in idx:
            im = self.load_image(i)
            h, w = im.shape[:2]
            b, c = self._pixel_boxes(i, w, h)
            images.append(im)
            boxes.append(b)
            classes.append(c)
        canvas, all_boxes = aug.mosaic_canvas(images, boxes, self.imgsz, rng)
        all_cls = np.concatenate(classes, 0)
        border = -self.imgsz // 2
        return aug.random_perspective(canvas, all_boxes, all_cls, self.hyp, rng, border=(border, border))

    def _load_single(self, index: int, rng: np.random.Generator | None):
        shape = tuple(self.shapes[index]) if self.shapes is not None else (self.imgsz, self.imgsz)
        im, info = letterbox_rect(self.load_image(index), shape, self.sizes[index], scaleup=self.augment)
        nh, nw = info.resized
        boxes, classes = self._pixel_boxes(index, nw, nh, float(info.pad[0]), float(info.pad[1]))
        if self.augment and rng is not None:
            im, boxes, classes = aug.random_perspective(im, boxes, classes, self.hyp, rng)
        return im, boxes, classes, info

    def __getitem__(self, index: int):
        rng = np.random.default_rng([self.seed, self.epoch, index]) if self.augment else None
        try:
            return self._sample(index, rng)
        except DataError as exc:  # the file went bad after the scan: substitute another image
            if self.strict or len(self) < 2:
                raise
            logger.warning("skipped at load: %s", exc)
            step = int(np.random.default_rng([self.seed, self.epoch, index, 1]).integers(len(self) - 1))
            return self._sample((index + 1 + step) % len(self), rng)

    def _sample(self, index: int, rng: np.random.Generator | None):
        ow, oh = self.sizes[index]
        if self.augment and self.mosaic and rng is not None and rng.random() < self.hyp.mosaic:
            im, boxes, classes = self._load_mosaic(index, rng)
            if self.hyp.mixup > 0 and rng.random() < self.hyp.mixup:
                j = int(rng.integers(0, len(self)))
                im, boxes, classes = aug.mixup((im, boxes, classes), self._load_mosaic(j, rng), rng)
            resized, pad = (oh, ow), (0, 0)  # ratio 1, pad 0
        else:
            im, boxes, classes, info = self._load_single(index, rng)
            resized, pad = info.resized, info.pad
        if self.augment and rng is not None:
            if self.albumentations is not None and self.albumentations.active:
                im, boxes, classes = self.albumentations(im, boxes, classes, rng)
            im = aug.augment_hsv(im, self.hyp, rng)
            im, boxes = aug.flip(im, boxes, self.hyp, rng)
        h, w = im.shape[:2]
        targets = np.zeros((len(boxes), 6), np.float32)
        if len(boxes):
            targets[:, 1] = classes
            targets[:, 2:] = xyxy_to_xywhn(boxes, w, h)
        path = os.fspath(self.images[index])
        info = SampleInfo(shape=(oh, ow), new_shape=(h, w), resized=resized, pad=pad, path=path)
        return to_chw_tensor(im), torch.from_numpy(targets), info


def collate(batch):
    """Stack samples: images uint8 [B, 3, H, W], targets [n, 6] with column 0 the batch index, infos."""
    images, targets, infos = zip(*batch, strict=True)
    for i, t in enumerate(targets):
        t[:, 0] = i
    return torch.stack(images, 0), torch.cat(targets, 0), list(infos)


def make_loader(
    dataset: YoloDataset,
    batch_size: int,
    workers: int = 2,
    shuffle: bool = False,
    seed: int = 0,
    rank: int = 0,
    world_size: int = 1,
):
    """A DataLoader over ``dataset`` with a ``DistributedSampler`` (also for one process).

    Call ``loader.sampler.set_epoch(e)`` and ``dataset.set_epoch(e)`` each epoch; workers are
    started per epoch so they see the dataset's epoch.
    """
    from torch.utils.data import DataLoader, DistributedSampler

    sampler = DistributedSampler(dataset, num_replicas=world_size, rank=rank, shuffle=shuffle, seed=seed,
                                 drop_last=False)
    nw = min(os.cpu_count() or 1, batch_size, workers)
    gen = torch.Generator()
    gen.manual_seed(seed)
    return DataLoader(
        dataset,
        batch_size=batch_size,
        sampler=sampler,
        num_workers=nw,
        collate_fn=collate,
        pin_memory=torch.cuda.is_available(),
        generator=gen,
        persistent_workers=False,
    )


def batches_per_epoch(n_images: int, batch_size: int, world_size: int = 1) -> int:
    """Number of batches one process sees per epoch."""
    return math.ceil(math.ceil(n_images / world_size) / batch_size)
