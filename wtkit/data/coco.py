"""COCO instances JSON for one split, built from per-image records.

Conventions (also in docs/dataset.md):

* ``categories``: ``id`` = the class index of the YOLO labels (0 ``rotor``, 1 ``blade``,
  2 ``tower``), so COCO and YOLO files share one id space; tools that treat category 0 as
  background must map ids (pycocotools and faster-coco-eval do not need to).
* ``images``: ``id`` = the file stem as an integer (``000042.jpg`` → 42; gen-data's stems are
  zero-padded indices), the id ``wtkit eval --save-predictions`` writes, so pycocotools scores
  those predictions against this file unchanged (see :func:`coco_image_ids`); ``file_name`` = the
  image file name (relative to ``images/<split>/``), ``width``/``height`` in pixels; images
  without objects are included; sorted by stem.
* ``annotations``: ids from 1 in image order then label order; ``bbox`` = ``[x, y, w, h]`` in
  pixels of the visible box (identical to the YOLO label); ``area`` = ``w · h`` of that exact
  integer pixel box (wtkit's COCO protocol rounds boxes read back from 6-decimal YOLO labels to
  0.01 px before the area, so both agree on small/medium/large); ``iscrowd`` 0; ``segmentation``
  empty.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from wtkit import __version__


def coco_image_ids(stems: Sequence[str]) -> list[int] | None:
    """COCO image ids of a split's images: ``int(stem)`` when every stem is a decimal number.

    COCO tools need integer ids; the predictions exchange format identifies an image by its file
    stem. When every stem is a number (``000042``; all gen-data datasets) and no two stems name
    the same number, the integer is the id in the instances files and in saved predictions alike
    (as YOLOv5's ``val.py --save-json`` writes ids). Otherwise there is no integer id that keeps
    the stem: ``None``, and the stems themselves are the ids.

    Args:
        stems: the file stems (or root-relative ids) of the split's images.
    """
    if not all(s.isascii() and s.isdigit() for s in stems):
        return None
    ids = [int(s) for s in stems]
    return ids if len(set(ids)) == len(ids) else None


def coco_instances(
    records: Iterable[Mapping[str, Any]], class_names: Sequence[str], description: str = ""
) -> dict[str, Any]:
    """The COCO instances dict of the given image records.

    Args:
        records: per-image records (see :mod:`wtkit.data.generate`): ``stem``, ``file``, ``width``,
            ``height`` and ``instances`` (those with ``labelled`` true become annotations; each has
            ``class_id`` and ``box`` = ``[x1, y1, x2, y2]`` in pixels).
        class_names: names by class index.
        description: free text for ``info.description``.
    """
    images: list[dict[str, Any]] = []
    annotations: list[dict[str, Any]] = []
    ordered = sorted(records, key=lambda r: r["stem"])
    ids = coco_image_ids([r["stem"] for r in ordered]) or list(range(1, len(ordered) + 1))
    for image_id, rec in zip(ids, ordered, strict=True):
        images.append(
            {
                "id": image_id,
                "file_name": rec["file"].rsplit("/", 1)[-1],
                "width": rec["width"],
                "height": rec["height"],
            }
        )
        for lab in rec["instances"]:
            if not lab["labelled"]:
                continue
            x1, y1, x2, y2 = lab["box"]
            w, h = x2 - x1, y2 - y1
            annotations.append(
                {
                    "id": len(annotations) + 1,
                    "image_id": image_id,
                    "category_id": lab["class_id"],
                    "bbox": [x1, y1, w, h],
                    "area": w * h,
                    "iscrowd": 0,
                    "segmentation": [],
                }
            )
    return {
        "info": {"description": description, "version": __version__, "contributor": "wtkit gen-data"},
        "licenses": [],
        "images": images,
        "annotations": annotations,
        "categories": [{"id": i, "name": name, "supercategory": "turbine"} for i, name in enumerate(class_names)],
    }
