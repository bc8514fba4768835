"""Assemble a dataset's shared files from its per-image records.

Runs once every image of ``0..N-1`` has its record (after a complete run, after the last shard,
or on ``--resume``). Every output is a pure function of the records, so it is byte-identical
however the images were produced; each file is written atomically and ``data.yaml`` comes last,
so its presence means the dataset is complete.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from wtkit import __version__
from wtkit.data.coco import coco_instances
from wtkit.data.genconfig import GenConfig
from wtkit.data.layout import Layout, stem_of
from wtkit.data.splits import SPLIT_NAMES
from wtkit.errors import DataError
from wtkit.fsio import atomic_open, atomic_write_json, atomic_write_text
from wtkit.viz.preview import write_preview

PREVIEW_IMAGES = 16
SIZE_PERCENTILES = (5, 25, 50, 75, 95)


def read_record(layout: Layout, stem: str) -> dict[str, Any]:
    """The record of one image; a :class:`DataError` naming the file if it is unreadable."""
    path = layout.record(stem)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError(f"{path}: image record missing; run again with --resume") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: unreadable image record ({exc}); delete it and run again with --resume") from None


def dataset_stats(records: Sequence[dict[str, Any]], class_names: Sequence[str]) -> dict[str, Any]:
    """Counts per split and class, and box-size distribution per class, of labelled instances.

    Box size is ``sqrt(w · h)`` of the visible box in pixels; ``coco_size`` counts boxes by area
    (small < 32², medium < 96², large otherwise).
    """
    per_split = {
        s: {"images": 0, "background_images": 0, "instances": dict.fromkeys(class_names, 0)} for s in SPLIT_NAMES
    }
    sizes: dict[str, list[float]] = {c: [] for c in class_names}
    unlabelled = dict.fromkeys(class_names, 0)
    for rec in records:
        split = per_split[rec["split"]]
        split["images"] += 1
        labelled = [i for i in rec["instances"] if i["labelled"]]
        split["background_images"] += not labelled
        for inst in rec["instances"]:
            name = class_names[inst["class_id"]]
            if not inst["labelled"]:
                unlabelled[name] += 1
                continue
            split["instances"][name] += 1
            x1, y1, x2, y2 = inst["box"]
            sizes[name].append(float(np.sqrt((x2 - x1) * (y2 - y1))))
    box_size: dict[str, Any] = {}
    for name, values in sizes.items():
        arr = np.asarray(values, float)
        entry: dict[str, Any] = {"count": int(arr.size)}
        if arr.size:
            pct = np.percentile(arr, SIZE_PERCENTILES)
            entry.update({f"p{p}": round(float(v), 2) for p, v in zip(SIZE_PERCENTILES, pct, strict=True)})
            entry.update(
                small=int((arr < 32).sum()), medium=int(((arr >= 32) & (arr < 96)).sum()), large=int((arr >= 96).sum())
            )
        box_size[name] = entry
    return {"splits": per_split, "box_size_px": box_size, "unlabelled_instances": unlabelled}


def data_yaml_text(root: Path, class_names: Sequence[str]) -> str:
    """The YOLOv5 ``data.yaml`` (``path`` absolute, so YOLOv5 and other readers find the images).

    Every split key is written, an empty split too (its folders exist and hold no image): YOLOv5's
    ``val.py`` and ``train.py`` require ``train`` and ``val`` even to score only ``test``.

    Args:
        root: the dataset folder.
        class_names: names by class index.
    """
    doc: dict[str, Any] = {"path": str(root)}
    doc.update({s: f"images/{s}" for s in SPLIT_NAMES})
    doc.update(nc=len(class_names), names=list(class_names))
    return "# wtkit synthetic turbine dataset (YOLOv5 layout)\n" + yaml.safe_dump(doc, sort_keys=False)


def finalize(cfg: GenConfig, layout: Layout, class_names: Sequence[str]) -> dict[str, Any]:
    """Write manifest, COCO files, stats, preview and data.yaml from all records; return the stats.

    Raises:
        DataError: when a record is missing or unreadable.
    """
    stems = [stem_of(i, cfg.num_images) for i in range(cfg.num_images)]
    records: list[dict[str, Any]] = []
    with atomic_open(layout.manifest) as fh:
        for stem in stems:
            rec = read_record(layout, stem)
            fh.write((json.dumps(rec, separators=(",", ":")) + "\n").encode("utf-8"))
            records.append(
                {k: rec[k] for k in ("index", "stem", "split", "file", "width", "height")}
                | {"instances": [{k: i[k] for k in ("class_id", "box", "labelled")} for i in rec["instances"]]}
            )
    description = f"wtkit synthetic wind turbines, seed {cfg.seed}, {cfg.num_images} images"
    for split in SPLIT_NAMES:
        split_records = [r for r in records if r["split"] == split]
        coco = coco_instances(split_records, class_names, description)
        atomic_write_json(layout.annotations(split), coco, indent=None)
    stats = {
        "wtkit_version": __version__,
        "seed": cfg.seed,
        "num_images": cfg.num_images,
        "resolution": list(cfg.resolution),
        **dataset_stats(records, class_names),
    }
    atomic_write_json(layout.stats, stats)
    preview_items = [
        (
            layout.root / r["file"],
            [(i["class_id"], *i["box"]) for i in r["instances"] if i["labelled"]],
        )
        for r in records[:PREVIEW_IMAGES]
    ]
    write_preview(layout.preview, preview_items, class_names)
    for split in SPLIT_NAMES:  # an empty split is an empty folder, so every path of data.yaml exists
        for kind in ("images", "labels"):
            (layout.root / kind / split).mkdir(parents=True, exist_ok=True)
    atomic_write_text(layout.data_yaml, data_yaml_text(layout.root, class_names))
    return stats
