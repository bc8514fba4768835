"""``wtkit import-masks``: photographs + semantic masks -> a wtkit dataset (YOLO, COCO, data.yaml).

Input (the WTA layout): a folder of photographs and a folder of masks with the same file stems,
one byte per pixel, 0 background, 1 blade, 2 tower (nacelle and hub painted as tower). Each mask
is separated into turbine instances by :func:`wtkit.data.masks.separate_instances`.

Output, the layout ``gen-data`` writes (docs/dataset.md), with the same classes::

    OUT/images/<split>/<name>              the photographs (copies, or symlinks with ``link``)
    OUT/labels/<split>/<stem>.txt          YOLO labels ``class cx cy w h``
    OUT/annotations/instances_<split>.json COCO (written by wtkit.data.coco), every split
    OUT/manifest.jsonl                     one line per image: site, split, instances, turbines
    OUT/stats.json                         counts per split, class and site; box sizes
    OUT/preview.jpg                        16 photographs spread over the dataset, boxes drawn
    OUT/sites/<site>.txt, <site>.yaml      every image of a site, as a data.yaml with ``val``
    OUT/import.yaml                        the options of the import
    OUT/data.yaml                          YOLOv5 dataset file (written last)

Splits: every image goes to ``split``, except the images of ``val_site`` (to ``val``) and
``test_site`` (to ``test``), so a site-held-out protocol is one option away. The site of an
image is the first group of ``site_pattern`` matched against its stem (``envA`` in ``envA_01``).
"""

from __future__ import annotations

import json
import logging
import os
import re
import shutil
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from wtkit import __version__
from wtkit.data.coco import coco_instances
from wtkit.data.finalize import data_yaml_text, dataset_stats
from wtkit.data.labels import yolo_line
from wtkit.data.masks import CLASS_NAMES, SeparationConfig, separate_instances
from wtkit.data.splits import SPLIT_NAMES
from wtkit.data.yolo import IMAGE_SUFFIXES, image_size
from wtkit.errors import ConfigError, DataError
from wtkit.fsio import atomic_open, atomic_write_json, atomic_write_text, is_temp_file
from wtkit.viz.preview import write_preview

log = logging.getLogger(__name__)

MASK_SUFFIXES: tuple[str, ...] = (".png", ".bmp", ".tif", ".tiff")
OUTPUT_DIRS: tuple[str, ...] = ("images", "labels", "annotations", "sites")
OUTPUT_FILES: tuple[str, ...] = ("manifest.jsonl", "stats.json", "preview.jpg", "import.yaml", "data.yaml")
PREVIEW_IMAGES = 16

ProgressFn = Callable[[int, int], None]


@dataclass(frozen=True)
class ImportConfig:
    """Options of :func:`import_masks` (the ``wtkit import-masks`` flags)."""

    images: Path
    """Folder of photographs (``jpg jpeg png bmp tif tiff webp``; not searched recursively)."""
    masks: Path
    """Folder of semantic masks named like the photographs (``<stem>.png``)."""
    out: Path
    """Dataset folder to create (must be empty or absent unless ``overwrite``)."""
    split: str | None = None
    """Split of the images not held out: default ``val``, or ``train`` when a site is held out."""
    val_site: str | None = None
    """Site whose images form the ``val`` split."""
    test_site: str | None = None
    """Site whose images form the ``test`` split."""
    site_pattern: str = r"^([^_]+)_"
    """Regular expression whose first group, searched in the file stem, is the site."""
    link: bool = False
    """Symlink the photographs instead of copying them (the dataset then needs the originals)."""
    overwrite: bool = False
    """Replace a dataset that an earlier import wrote in ``out`` (other files are kept)."""
    workers: int = 1
    """Processes that separate masks in parallel."""
    separation: SeparationConfig = field(default_factory=SeparationConfig)
    """Mask values and thresholds of the instance separation."""

    def __post_init__(self) -> None:
        if self.split is not None and self.split not in SPLIT_NAMES:
            raise ConfigError(f"--split: expected one of {', '.join(SPLIT_NAMES)}, got {self.split!r}")
        if self.val_site is not None and self.val_site == self.test_site:
            raise ConfigError(f"--val-site and --test-site are both {self.val_site!r} (expected two sites)")
        try:
            pattern = re.compile(self.site_pattern)
        except re.error as exc:
            raise ConfigError(f"--site-pattern: {self.site_pattern!r} is not a regular expression ({exc})") from None
        if pattern.groups < 1:
            raise ConfigError(f"--site-pattern: {self.site_pattern!r} has no group (expected one, e.g. '^([^_]+)_')")
        if self.workers < 1:
            raise ConfigError(f"--workers: {self.workers} is below 1 (expected a value >= 1)")
        sep = self.separation
        if sep.blade_value == sep.tower_value:
            raise ConfigError(f"--blade-value and --tower-value are both {sep.blade_value} (expected two values)")
        if sep.min_pixels < 1:
            raise ConfigError(f"--min-pixels: {sep.min_pixels} is below 1 (expected a value >= 1)")

    @property
    def default_split(self) -> str:
        if self.split is not None:
            return self.split
        return "train" if (self.val_site or self.test_site) else "val"


@dataclass(frozen=True)
class ImportSummary:
    """What :func:`import_masks` wrote.

    Attributes:
        out: the dataset folder.
        stats: the content of ``stats.json``.
        seconds: wall time.
    """

    out: Path
    stats: dict[str, Any]
    seconds: float

    @property
    def data_yaml(self) -> Path:
        return self.out / "data.yaml"

    @property
    def preview(self) -> Path:
        return self.out / "preview.jpg"


@dataclass(frozen=True)
class _Source:
    stem: str
    image: Path
    mask: Path
    site: str
    split: str


# ---------------------------------------------------------------------------------------------
# input


def _list_files(folder: Path, suffixes: Sequence[str], what: str) -> dict[str, Path]:
    if not folder.is_dir():
        raise ConfigError(f"--{what}: {folder} is not a folder")
    found: dict[str, Path] = {}
    for p in sorted(folder.iterdir()):
        if not p.is_file() or p.suffix.lower() not in suffixes:
            continue
        if p.stem in found:
            raise DataError(f"{folder}: two files have the stem '{p.stem}' ({found[p.stem].name}, {p.name})")
        found[p.stem] = p
    return found


def _sources(cfg: ImportConfig) -> list[_Source]:
    """Pair photographs with masks and assign sites and splits; nothing is written."""
    images = _list_files(cfg.images, IMAGE_SUFFIXES, "images")
    if not images:
        raise DataError(f"{cfg.images}: no photographs found (suffixes: {' '.join(IMAGE_SUFFIXES)})")
    masks = _list_files(cfg.masks, MASK_SUFFIXES, "masks")
    missing = [s for s in images if s not in masks]
    if missing:
        raise DataError(
            f"{cfg.masks}: no mask for {len(missing)} photograph(s), e.g. {images[missing[0]].name} "
            f"(expected {missing[0]}.png)"
        )
    pattern = re.compile(cfg.site_pattern)
    sites: dict[str, str] = {}
    for stem in images:
        m = pattern.search(stem)
        if m is None or not m.group(1):
            if cfg.val_site or cfg.test_site:
                raise DataError(
                    f"{images[stem].name}: --site-pattern {cfg.site_pattern!r} finds no site in '{stem}'"
                )
            sites[stem] = ""
        else:
            sites[stem] = m.group(1)
    known = sorted({s for s in sites.values() if s})
    for flag, site in (("--val-site", cfg.val_site), ("--test-site", cfg.test_site)):
        if site is not None and site not in known:
            raise ConfigError(f"{flag}: no photograph of site {site!r} (sites found: {', '.join(known) or 'none'})")
    out = []
    for stem, path in images.items():
        site = sites[stem]
        split = "val" if site == cfg.val_site else "test" if site == cfg.test_site else cfg.default_split
        out.append(_Source(stem, path, masks[stem], site, split))
    return out


def read_mask(path: Path, size: tuple[int, int], cfg: SeparationConfig) -> np.ndarray:
    """Read one semantic mask and check it: 2-D, the photograph's size, known values only.

    Raises:
        DataError: naming the file and what is wrong.
    """
    mask = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if mask is None:
        raise DataError(f"{path}: not a readable image")
    if mask.ndim != 2:
        raise DataError(f"{path}: mask has {mask.shape[2]} channels (expected one value per pixel)")
    if (mask.shape[1], mask.shape[0]) != tuple(size):
        raise DataError(
            f"{path}: mask is {mask.shape[1]}x{mask.shape[0]} but its photograph is {size[0]}x{size[1]}"
        )
    values = np.unique(mask)
    bad = [int(v) for v in values if v not in (0, cfg.blade_value, cfg.tower_value)]
    if bad:
        raise DataError(
            f"{path}: mask value {bad[0]} (expected 0 background, {cfg.blade_value} blade, "
            f"{cfg.tower_value} tower)"
        )
    return mask


def _separate(args: tuple[_Source, SeparationConfig]) -> dict[str, Any]:
    """One photograph's record (runs in a worker process)."""
    src, sep = args
    width, height = image_size(src.image)
    mask = read_mask(src.mask, (width, height), sep)
    result = separate_instances(mask, sep)
    instances = [
        {
            "class": CLASS_NAMES[i.class_id],
            "class_id": i.class_id,
            "turbine": i.turbine,
            "blade": i.blade,
            "box": list(i.box),
            "pixels": i.pixels,
            "source": i.source,
            "labelled": True,
        }
        for i in result.instances
    ]
    return {
        "stem": src.stem,
        "split": src.split,
        "site": src.site,
        "file": f"images/{src.split}/{src.image.name}",
        "width": width,
        "height": height,
        "source_image": str(src.image),
        "source_mask": str(src.mask),
        "hubs": [
            {"x": round(h.x, 1), "y": round(h.y, 1), "radius": round(h.radius, 1), "from": h.source}
            for h in result.hubs
        ],
        "instances": instances,
    }


# ---------------------------------------------------------------------------------------------
# output


def _prepare_out(root: Path, overwrite: bool) -> None:
    if root.exists() and not root.is_dir():
        raise ConfigError(f"--out: {root} exists and is not a folder")
    if root.is_dir() and any(not is_temp_file(p) for p in root.iterdir()):
        if not overwrite:
            raise ConfigError(f"--out: {root} is not empty (use --overwrite to replace an earlier import)")
        if not (root / "import.yaml").is_file():
            raise ConfigError(f"--out: {root} is not empty and holds no import-masks dataset (no import.yaml)")
        for name in OUTPUT_DIRS:
            shutil.rmtree(root / name, ignore_errors=True)
        for name in OUTPUT_FILES:
            (root / name).unlink(missing_ok=True)
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out: cannot create {root} ({exc.strerror or exc})") from None


def _place_image(src: Path, dst: Path, link: bool) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    if link:
        tmp = dst.with_name(f".{dst.name}.link.tmp")
        tmp.unlink(missing_ok=True)
        os.symlink(src.resolve(), tmp)
        os.replace(tmp, dst)
        return
    with open(src, "rb") as fin, atomic_open(dst, fsync=False) as fout:
        shutil.copyfileobj(fin, fout, 1 << 20)


def _label_text(rec: dict[str, Any]) -> str:
    lines = [yolo_line(i["class_id"], i["box"], rec["width"], rec["height"]) for i in rec["instances"]]
    return "".join(line + "\n" for line in lines)


def _site_files(root: Path, records: list[dict[str, Any]]) -> None:
    """``sites/<site>.txt`` (image list) and ``sites/<site>.yaml`` (a data.yaml with that list as val)."""
    by_site: dict[str, list[str]] = {}
    for rec in records:
        if rec["site"]:
            by_site.setdefault(rec["site"], []).append(rec["file"])
    for site, files in sorted(by_site.items()):
        atomic_write_text(root / "sites" / f"{site}.txt", "".join(f"../{f}\n" for f in files))
        doc = {"path": "..", "val": f"sites/{site}.txt", "nc": len(CLASS_NAMES), "names": list(CLASS_NAMES)}
        text = f"# every photograph of site {site} as the val split\n" + yaml.safe_dump(doc, sort_keys=False)
        atomic_write_text(root / "sites" / f"{site}.yaml", text)


def _site_stats(records: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for rec in records:
        entry = out.setdefault(rec["site"] or "-", {"images": 0, "instances": dict.fromkeys(CLASS_NAMES, 0)})
        entry["images"] += 1
        for inst in rec["instances"]:
            entry["instances"][inst["class"]] += 1
    return dict(sorted(out.items()))


def _config_doc(cfg: ImportConfig) -> dict[str, Any]:
    return {
        "wtkit_version": __version__,
        "images": str(cfg.images),
        "masks": str(cfg.masks),
        "split": cfg.default_split,
        "val_site": cfg.val_site,
        "test_site": cfg.test_site,
        "site_pattern": cfg.site_pattern,
        "link": cfg.link,
        "separation": asdict(cfg.separation),
    }


def import_masks(cfg: ImportConfig, progress: ProgressFn | None = None) -> ImportSummary:
    """Turn a folder of photographs and semantic masks into a wtkit dataset.

    Every input is checked (pairs, sites, mask sizes and values) before the output folder is
    touched; files are written atomically and ``data.yaml`` last.

    Raises:
        ConfigError: bad options or an output folder that cannot be used.
        DataError: a photograph without mask, an unreadable or malformed mask (naming the file).
    """
    t0 = time.perf_counter()
    cfg = replace(cfg, images=Path(cfg.images), masks=Path(cfg.masks), out=Path(cfg.out))
    sources = _sources(cfg)
    for src in sources:  # sizes and values first: a bad mask is reported before anything is written
        read_mask(src.mask, image_size(src.image), cfg.separation)
    root = cfg.out.resolve()
    _prepare_out(root, cfg.overwrite)
    atomic_write_text(root / "import.yaml", yaml.safe_dump(_config_doc(cfg), sort_keys=False))
    jobs = [(src, cfg.separation) for src in sources]
    records: list[dict[str, Any]] = []
    pool = ProcessPoolExecutor(max_workers=cfg.workers) if cfg.workers > 1 and len(jobs) > 1 else None
    try:
        results = pool.map(_separate, jobs, chunksize=4) if pool is not None else map(_separate, jobs)
        for k, (src, rec) in enumerate(zip(sources, results, strict=True)):
            _place_image(src.image, root / rec["file"], cfg.link)
            atomic_write_text(root / "labels" / src.split / f"{src.stem}.txt", _label_text(rec), fsync=False)
            records.append(rec)
            if progress is not None:
                progress(k + 1, len(sources))
    finally:
        if pool is not None:
            pool.shutdown()
    with atomic_open(root / "manifest.jsonl") as fh:
        for rec in records:
            fh.write((json.dumps(rec, separators=(",", ":")) + "\n").encode("utf-8"))
    description = f"photographs of {cfg.images.name} with instances from the masks in {cfg.masks.name}"
    for split in SPLIT_NAMES:  # every split, an empty one too (as gen-data: YOLOv5 wants train and val)
        (root / "images" / split).mkdir(parents=True, exist_ok=True)
        (root / "labels" / split).mkdir(parents=True, exist_ok=True)
        coco = coco_instances([r for r in records if r["split"] == split], CLASS_NAMES, description)
        coco["info"]["contributor"] = "wtkit import-masks"
        atomic_write_json(root / "annotations" / f"instances_{split}.json", coco, indent=None)
    stats = {
        "wtkit_version": __version__,
        "num_images": len(records),
        **dataset_stats(records, CLASS_NAMES),
        "sites": _site_stats(records),
    }
    atomic_write_json(root / "stats.json", stats)
    _site_files(root, records)
    picks = np.linspace(0, len(records) - 1, min(PREVIEW_IMAGES, len(records))).round().astype(int)
    items = [
        (root / records[i]["file"], [(inst["class_id"], *inst["box"]) for inst in records[i]["instances"]])
        for i in sorted(set(picks.tolist()))
    ]
    write_preview(root / "preview.jpg", items, CLASS_NAMES)
    header = "# wtkit dataset imported from photographs and semantic masks (YOLOv5 layout)\n"
    text = data_yaml_text(root, CLASS_NAMES).split("\n", 1)[1]
    atomic_write_text(root / "data.yaml", header + text)
    seconds = time.perf_counter() - t0
    log.info("imported %d photographs into %s in %.1f s", len(records), root, seconds)
    return ImportSummary(out=root, stats=stats, seconds=seconds)
