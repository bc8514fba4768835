"""Metric time of ``wtkit eval --map --predictions`` against bare faster-coco-eval and pycocotools.

Writes ``benchmarks/results/eval.json``. A synthetic YOLO dataset is written to a temporary folder:
5,000 images (640x480; hard links of one PNG, so image headers are really read) x 3 classes,
~10 ground-truth boxes and ~50 predictions per image (perturbed copies of the boxes plus random
false positives, scores rounded to 4 decimals so ties occur). Predictions already exist; what is
timed is the metric computation:

* ``wtkit``: the whole ``--predictions`` evaluation as the CLI runs it: read ``data.yaml``, 5,000
  label files and image headers, parse the predictions JSON, both protocols (COCO via
  faster-coco-eval and YOLOv5) -> ``EvalResult`` (no plots, no JSON output).
* ``faster_coco_eval``: ``COCO(gt.json)``, ``loadRes(pred.json)``, ``evaluate``, ``accumulate``,
  ``summarize`` on the equivalent COCO files (integer image ids in the same order).
* ``pycocotools``: the same calls with pycocotools.

Targets: wtkit <= 1.5x faster_coco_eval, and >= 4x faster than pycocotools. The COCO numbers of
the three must agree exactly (same image-id order, so equal scores are ordered alike).

Usage: ``python benchmarks/bench_eval.py [--images 5000] [--repeats 5]``
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from _results import write_results  # paths relative to the repository (this folder is on sys.path)

RESULTS = Path(__file__).resolve().parent / "results" / "eval.json"
W, H, NC = 640, 480, 3


def make_data(root: Path, n_images: int, seed: int = 0) -> dict:
    """Write the YOLO dataset, the wtkit predictions JSON and the COCO gt/results JSON files."""
    import cv2

    (root / "images" / "val").mkdir(parents=True)
    (root / "labels" / "val").mkdir(parents=True)
    template = root / "template.png"
    cv2.imwrite(str(template), np.full((H, W, 3), 90, np.uint8))
    images, anns, preds_stem, preds_int = [], [], [], []
    aid = 1
    for i in range(n_images):
        rng = np.random.default_rng([seed, i])
        stem = f"{i:06d}"
        try:
            os.link(template, root / "images" / "val" / f"{stem}.png")
        except OSError:
            (root / "images" / "val" / f"{stem}.png").write_bytes(template.read_bytes())
        n = int(rng.integers(7, 14))
        wh = rng.uniform(6, 220, (n, 2))
        xy = rng.uniform(0, 1, (n, 2)) * (np.array([W, H]) - wh)
        cls = rng.integers(0, NC, n)
        rows = [
            f"{c} {(x + w / 2) / W:.6f} {(y + h / 2) / H:.6f} {w / W:.6f} {h / H:.6f}"
            for (x, y), (w, h), c in zip(xy, wh, cls, strict=True)
        ]
        (root / "labels" / "val" / f"{stem}.txt").write_text("\n".join(rows) + "\n")
        images.append({"id": i, "width": W, "height": H, "file_name": f"{stem}.png"})
        for line in rows:  # the COCO ground truth is the label file, read back at its precision
            c, cx, cy, w, h = (float(v) for v in line.split())
            box = [(cx - w / 2) * W, (cy - h / 2) * H, w * W, h * H]
            anns.append(
                {"id": aid, "image_id": i, "category_id": int(c), "bbox": box, "area": box[2] * box[3], "iscrowd": 0}
            )
            aid += 1
        m = 50
        src = rng.integers(0, n, m)
        true = rng.random(m) < 0.7
        pxy = np.where(true[:, None], xy[src] + rng.normal(0, 4, (m, 2)), rng.uniform(0, 500, (m, 2)))
        pwh = np.where(true[:, None], wh[src] * rng.uniform(0.85, 1.15, (m, 2)), rng.uniform(6, 150, (m, 2)))
        pcls = np.where(rng.random(m) < 0.9, cls[src], rng.integers(0, NC, m))
        score = np.round(rng.random(m) * np.where(true, 1.0, 0.6), 4)
        for k in range(m):
            bbox = [round(float(v), 2) for v in (*pxy[k], *pwh[k])]
            d = {"category_id": int(pcls[k]), "bbox": bbox, "score": float(score[k])}
            preds_stem.append({"image_id": stem, **d})
            preds_int.append({"image_id": i, **d})
    (root / "data.yaml").write_text("path: .\nval: images/val\nnames: [rotor, blade, tower]\n")
    gt = {"images": images, "annotations": anns, "categories": [{"id": c, "name": str(c)} for c in range(NC)]}
    (root / "gt.json").write_text(json.dumps(gt))
    (root / "pred_wtkit.json").write_text(json.dumps(preds_stem))
    (root / "pred_coco.json").write_text(json.dumps(preds_int))
    return {"images": n_images, "gt_boxes": len(anns), "predictions": len(preds_stem)}


def run_wtkit(root: Path) -> tuple[tuple[float, float], list[float], dict]:
    """Returns ((wall s, CPU s), the nine COCO numbers, wall time of the three parts)."""
    from wtkit.data.yolo import load_data_yaml
    from wtkit.eval import GroundTruth, Predictions, evaluate

    c0, t0 = time.process_time(), time.perf_counter()
    spec = load_data_yaml(root / "data.yaml")
    gt = GroundTruth.from_dataset(spec, "val")
    t1 = time.perf_counter()
    preds = Predictions.from_coco_json(root / "pred_wtkit.json", gt, spec.nc)
    t2 = time.perf_counter()
    r = evaluate(gt, preds, spec.names)
    t3, c3 = time.perf_counter(), time.process_time()
    c = r.coco
    stats = [c.map, c.map50, c.map75, c.map_small, c.map_medium, c.map_large, c.ar1, c.ar10, c.ar100]
    parts = {"read_dataset_s": t1 - t0, "read_predictions_s": t2 - t1, "both_protocols_s": t3 - t2}
    return (t3 - t0, c3 - c0), stats, parts


def _run_cocoeval(coco_cls, eval_cls, root: Path, **kwargs) -> tuple[tuple[float, float], list[float]]:
    with contextlib.redirect_stdout(io.StringIO()):
        c0, t0 = time.process_time(), time.perf_counter()
        gt = coco_cls(str(root / "gt.json"))
        dt = gt.loadRes(str(root / "pred_coco.json"))
        ev = eval_cls(gt, dt, "bbox", **kwargs)
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
        seconds = (time.perf_counter() - t0, time.process_time() - c0)
    return seconds, [float(v) for v in ev.stats[:9]]


def run_faster(root: Path) -> tuple[tuple[float, float], list[float]]:
    from faster_coco_eval import COCO, COCOeval_faster

    return _run_cocoeval(COCO, COCOeval_faster, root, print_function=lambda *a: None)


def run_pycocotools(root: Path) -> tuple[tuple[float, float], list[float]]:
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    return _run_cocoeval(COCO, COCOeval, root)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--images", type=int, default=5000)
    ap.add_argument("--repeats", type=int, default=5, help="interleaved runs of wtkit and faster-coco-eval")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="wtkit-bench-eval-") as tmp:
        root = Path(tmp)
        t = time.perf_counter()
        sizes = make_data(root, args.images)
        make_s = time.perf_counter() - t
        wtkit_s, faster_s, parts = [], [], []
        for _ in range(args.repeats):  # interleaved so a busy spell hits both
            s, fast_stats = run_faster(root)
            faster_s.append(s)
            s, wt_stats, p = run_wtkit(root)
            wtkit_s.append(s)
            parts.append(p)
        py_s, py_stats = run_pycocotools(root)
    load_after = os.getloadavg()
    wt_wall, fa_wall = min(w for w, _ in wtkit_s), min(w for w, _ in faster_s)
    wt_cpu, fa_cpu = statistics.median(c for _, c in wtkit_s), statistics.median(c for _, c in faster_s)
    py_wall, py_cpu = py_s
    labels = ["map", "map50", "map75", "map_small", "map_medium", "map_large", "ar1", "ar10", "ar100"]
    cpu_ratio, py_ratio = wt_cpu / fa_cpu, py_cpu / wt_cpu
    result = {
        "benchmark": "wtkit eval --map --predictions: metric time after predictions exist",
        "data": {**sizes, "classes": NC, "image_size": [W, H], "generate_s": round(make_s, 2)},
        "seconds": {
            "wtkit_whole_eval_cpu": round(wt_cpu, 3),
            "faster_coco_eval_cpu": round(fa_cpu, 3),
            "pycocotools_cpu": round(py_cpu, 3),
            "wtkit_whole_eval_wall_best": round(wt_wall, 3),
            "faster_coco_eval_wall_best": round(fa_wall, 3),
            "pycocotools_wall": round(py_wall, 3),
            "wtkit_runs_wall_cpu": [[round(w, 3), round(c, 3)] for w, c in wtkit_s],
            "faster_coco_eval_runs_wall_cpu": [[round(w, 3), round(c, 3)] for w, c in faster_s],
            "wtkit_parts_wall_median": {k: round(statistics.median(p[k] for p in parts), 3) for k in parts[0]},
        },
        "ratios": {
            "wtkit_over_faster_coco_eval_cpu": round(cpu_ratio, 3),
            "pycocotools_over_wtkit_cpu": round(py_ratio, 3),
            "wtkit_over_faster_coco_eval_wall_best": round(wt_wall / fa_wall, 3),
            "pycocotools_over_wtkit_wall": round(py_wall / wt_wall, 3),
        },
        "targets": {
            "wtkit_over_faster_coco_eval_max": 1.5,
            "pycocotools_over_wtkit_min": 4.0,
            "met": bool(cpu_ratio <= 1.5 and py_ratio >= 4.0),
            "judged_on": "CPU time (process_time; all three are single-threaded), as the machine is shared",
        },
        "coco_stats": {
            "labels": labels,
            "wtkit": wt_stats,
            "faster_coco_eval": fast_stats,
            "pycocotools": py_stats,
            "max_abs_diff_vs_pycocotools": max(abs(a - b) for a, b in zip(wt_stats, py_stats, strict=True)),
        },
        "notes": (
            "wtkit includes reading 5,000 label files and image headers (the baselines read one GT json). "
            "wtkit pauses Python's cyclic GC while parsing JSON and building COCO dicts; the baselines run as "
            "shipped. CPU times: median of the interleaved repeats; wall: best run; pycocotools runs once."
        ),
        "machine": {
            "python": platform.python_version(),
            "cpu_count": os.cpu_count(),
            "platform": platform.platform(),
            "loadavg_before": [round(v, 2) for v in load_before],
            "loadavg_after": [round(v, 2) for v in load_after],
        },
    }
    write_results(args.out, result)
    print(json.dumps({k: result[k] for k in ("seconds", "ratios", "targets")}, indent=2))


if __name__ == "__main__":
    main()
