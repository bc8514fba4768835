"""Figures of a detector on labelled photographs: predictions beside ground truth, the worst
false positives and the worst misses (docs/real-photos.md).

    python scripts/real_figures.py --data DATASET/data.yaml --split val \
        --predictions runs/real/preds_640.json --out docs/real \
        --examples envA_40 envB_15 envC_12 envC_43

Inputs are those of ``wtkit eval --map --predictions``. A false positive is a prediction scoring
at least ``--conf`` that overlaps no labelled box of any class (IoU < 0.1): background taken for
a turbine; the most confident come first, one per photograph. A miss is a labelled box that no
prediction of its class (score >= ``--conf``) covers at IoU 0.5; the largest come first, one per
photograph. Writes ``examples.png``, ``false_positives.png`` and ``misses.png`` (palette PNGs).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from wtkit.data.yolo import load_data_yaml
from wtkit.detect.boxes import box_iou
from wtkit.eval.inputs import GroundTruth, Predictions
from wtkit.viz.real import comparison_tile, highlight_tile, sheet, write_small_png


def _labelled(boxes: np.ndarray, classes: np.ndarray) -> list[tuple[int, float, float, float, float]]:
    return [(int(c), *map(float, b)) for b, c in zip(boxes, classes, strict=True)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, type=Path)
    ap.add_argument("--split", default="val")
    ap.add_argument("--predictions", required=True, type=Path)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--examples", nargs="+", default=[], help="image stems for examples.png")
    ap.add_argument("--conf", type=float, default=0.25)
    ap.add_argument("--count", type=int, default=6, help="false positives and misses shown")
    ap.add_argument("--width", type=int, default=320, help="px per photograph")
    args = ap.parse_args()

    spec = load_data_yaml(args.data)
    gt = GroundTruth.from_dataset(spec, args.split)
    preds = Predictions.from_coco_json(args.predictions, gt, spec.nc)
    names = spec.names
    index = gt.index()

    def image(i: int) -> np.ndarray:
        img = cv2.imread(str(gt.paths[i]), cv2.IMREAD_COLOR)
        if img is None:
            raise SystemExit(f"{gt.paths[i]}: not a readable image")
        return img

    fps, misses = [], []
    for i in range(len(gt)):
        gb, gc = gt.image(i)
        pb, ps, pc = preds.image(i)
        keep = ps >= args.conf
        pb, ps, pc = pb[keep], ps[keep], pc[keep]
        if len(pb):
            any_iou = box_iou(pb, gb).max(axis=1) if len(gb) else np.zeros(len(pb))
            bg = np.flatnonzero(any_iou < 0.1)
            if bg.size:
                k = bg[np.argmax(ps[bg])]
                fps.append((float(ps[k]), i, pb[k], int(pc[k])))
        for j in range(len(gb)):
            same = pc == gc[j]
            best = float(box_iou(gb[j : j + 1], pb[same]).max()) if same.any() else 0.0
            if best < 0.5:
                w, h = gb[j, 2] - gb[j, 0], gb[j, 3] - gb[j, 1]
                misses.append((float(w * h), i, gb[j], int(gc[j]), best))
    # one per photograph, worst first
    def first_per_image(items: list, key) -> list:
        seen, out = set(), []
        for it in sorted(items, key=key, reverse=True):
            if it[1] not in seen:
                seen.add(it[1])
                out.append(it)
        return out[: args.count]

    args.out.mkdir(parents=True, exist_ok=True)
    written = []
    if args.examples:
        tiles = []
        for stem in args.examples:
            i = index[stem]
            gb, gc = gt.image(i)
            pb, ps, pc = preds.image(i)
            scored = [(int(c), *map(float, b), float(s)) for b, s, c in zip(pb, ps, pc, strict=True)]
            tiles.append(comparison_tile(image(i), _labelled(gb, gc), scored, names, args.width, args.conf, stem))
        written.append(write_small_png(args.out / "examples.png", sheet(tiles, cols=1)))
    def fp_text(t: tuple) -> str:
        return f"{gt.stems[t[1]]}  {names[t[3]]} {t[0]:.2f}, no label"

    def miss_text(t: tuple) -> str:
        return f"{gt.stems[t[1]]}  {names[t[3]]} missed (best IoU {t[4]:.2f})"

    for name, items, text in (("false_positives.png", fps, fp_text), ("misses.png", misses, miss_text)):
        chosen = first_per_image(items, key=lambda t: t[0])
        if not chosen:
            continue
        tiles = []
        for t in chosen:
            gb, gc = gt.image(t[1])
            tiles.append(highlight_tile(image(t[1]), t[2], _labelled(gb, gc), names, args.width, text(t)))
        written.append(write_small_png(args.out / name, sheet(tiles, cols=2)))
    for p in written:
        print(f"wrote {p} ({p.stat().st_size // 1024} KB)")


if __name__ == "__main__":
    main()
