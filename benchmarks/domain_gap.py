"""Where renders and photographs differ: box statistics and image statistics, side by side.

For each dataset given (``NAME=DATA_YAML[:SPLIT]``), over the images of the split: per class, the
number of boxes per image, the box size relative to the image (square root of the area fraction)
and the share of boxes that touch the image border; per image, the mean luminance, saturation and
RMS contrast (of the image resized to 640 px wide) and its sharpness (variance of the Laplacian at
that width). Quantiles (10, 50, 90 %) of each go to ``--out`` (JSON), histograms to ``--figure``.

Usage: ``python benchmarks/domain_gap.py real=data/wta/data.yaml:val
synthetic=data/test-seed1/data.yaml:test [--out docs/real/domain_gap.json]
[--figure docs/real/domain_gap.png]``
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

from wtkit.data.yolo import label_path, list_images, load_data_yaml, read_labels
from wtkit.eval.run import report_path as rel

ROOT = Path(__file__).resolve().parent.parent
CLASSES = ("rotor", "blade", "tower")
QUANTILES = (0.1, 0.5, 0.9)


def measure(data_yaml: Path, split: str) -> dict:
    sizes = {c: [] for c in CLASSES}
    border = {c: [] for c in CLASSES}
    per_image = {c: [] for c in CLASSES}
    lum, sat, contrast, sharp = [], [], [], []
    images = list_images(load_data_yaml(data_yaml), split)
    for image in images:
        bgr = cv2.imread(str(image), cv2.IMREAD_COLOR)
        h, w = bgr.shape[:2]
        small = cv2.resize(bgr, (640, max(1, round(640 * h / w))), interpolation=cv2.INTER_AREA)
        grey = cv2.cvtColor(small, cv2.COLOR_BGR2GRAY).astype(np.float32) / 255.0
        hsv = cv2.cvtColor(small, cv2.COLOR_BGR2HSV)
        lum.append(float(grey.mean()))
        sat.append(float(hsv[..., 1].mean()) / 255.0)
        contrast.append(float(grey.std()))
        sharp.append(float(cv2.Laplacian(grey, cv2.CV_32F).var()))
        counts = dict.fromkeys(CLASSES, 0)
        for c, xc, yc, bw, bh in read_labels(label_path(image), len(CLASSES), np.float64).tolist():
            name = CLASSES[int(c)]
            counts[name] += 1
            sizes[name].append(float(np.sqrt(bw * bh)))
            touches = xc - bw / 2 <= 0.002 or yc - bh / 2 <= 0.002 or xc + bw / 2 >= 0.998 or yc + bh / 2 >= 0.998
            border[name].append(float(touches))
        for name in CLASSES:
            per_image[name].append(counts[name])

    def q(values: list[float]) -> list[float] | None:
        return [round(float(v), 4) for v in np.quantile(values, QUANTILES)] if values else None

    return {
        "images": len(images),
        "per_class": {
            c: {"boxes": len(sizes[c]), "boxes_per_image": round(float(np.mean(per_image[c])), 3),
                "relative_size_q": q(sizes[c]), "share_touching_border": round(float(np.mean(border[c])), 3)
                if border[c] else None}
            for c in CLASSES
        },
        "image": {"luminance_q": q(lum), "saturation_q": q(sat), "rms_contrast_q": q(contrast),
                  "laplacian_var_q": q(sharp)},
        "_raw": {"sizes": sizes, "lum": lum, "sat": sat, "contrast": contrast, "sharp": sharp},
    }


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), constrained_layout=True)
    panels = [(f"{c} box size (sqrt of area fraction)", lambda r, c=c: r["_raw"]["sizes"][c], (0, 1)) for c in CLASSES]
    panels += [("mean luminance", lambda r: r["_raw"]["lum"], (0, 1)),
               ("mean saturation", lambda r: r["_raw"]["sat"], (0, 1)),
               ("sharpness (log10 Laplacian variance)", lambda r: np.log10(np.maximum(r["_raw"]["sharp"], 1e-6)),
                (-4, 0))]
    for ax, (title, get, rng) in zip(axes.flat, panels, strict=True):
        for name, r in results.items():
            values = get(r)
            if len(values):
                ax.hist(values, bins=30, range=rng, density=True, histtype="step", lw=1.5, label=name)
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("datasets", nargs="+", help="NAME=DATA_YAML[:SPLIT] (split default val)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "real" / "domain_gap.json")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "real" / "domain_gap.png")
    args = ap.parse_args()
    results = {}
    sources = {}
    for item in args.datasets:
        name, _, rest = item.partition("=")
        yaml_path, _, split = rest.partition(":")
        split = split or "val"
        results[name] = measure(Path(yaml_path), split)
        sources[name] = {"data": rel(Path(yaml_path)), "split": split}
    plot(results, args.figure)
    from wtkit.fsio import atomic_write_json

    out = {"sources": sources, "quantiles": list(QUANTILES),
           "datasets": {k: {kk: vv for kk, vv in v.items() if kk != "_raw"} for k, v in results.items()}}
    atomic_write_json(args.out, out)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
