"""Scene ablation: which generator changes make the synthetic detector better on real photographs.

Each arm renders the same number of training images from its own pair of scene configs (a
default-type scene and a close-range-type scene, like the shipped detector's training set) and
continues the starting weights (``--weights``; default the shipped detector; the committed table
started every arm from version 3, see ``docs/real-photos.md``, section 6) on them for the same
number of epochs with the same settings; only the scene differs. Arms:

- ``control``: today's default scene and ``data/close-range.yaml`` (what more training alone gives);
- ``pylons``: the same plus power lines on lattice pylons (``data/scene-pylons.yaml``,
  ``data/close-range-pylons.yaml``);
- ``transfer``: pylons plus blade close-ups (``data/scene-transfer.yaml``,
  ``data/close-range-transfer.yaml``);
- ``detail``: pylons, blade close-ups and fine ground detail (``data/scene-detail.yaml``,
  ``data/close-range-detail.yaml``);
- ``exposure``: ``detail`` plus the camera's automatic exposure and a steeper tone curve
  (``data/scene-exposure.yaml``, ``data/close-range-exposure.yaml``);
- ``dry``: ``exposure`` plus dry land, the green fields turned towards soil and scrub
  (``data/scene-dry.yaml``, ``data/close-range-dry.yaml``);
- ``framing``: ``exposure`` with larger rotors and nearer neighbours in the default-type scenes, the box
  sizes of the photographs (``data/scene-framing.yaml``, ``data/close-range-framing.yaml``).

Every arm's ``last.pt`` (no selection on a validation split: the arms' validation splits differ)
and the starting weights are scored with ``wtkit eval --map`` on the real photographs of
``--real`` (all of them: no synthetic model sees a photograph, so every site is held out; per
site too) at 640 and 320, and on the synthetic test split ``--synthetic`` at 320 and 640. Reports
go to ``--out/<arm>_<real|synthetic>_<imgsz>[_<site>].json``; ``--out/ablation.json`` gathers
them with the training time, ``--out/ablation.png`` plots them. Datasets are generated under
``data/ablation/<arm>``, runs under ``--runs``; a killed run resumes when the script is started
again, finished steps are skipped.

Usage: ``python benchmarks/scene_ablation.py [--weights W] [--arm control --arm pylons --arm transfer
--arm detail --arm exposure --arm dry --arm framing] [--real data/wta] [--synthetic data/test-seed1]
[--epochs 8] [--out docs/scene-ablation]``
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from real_learning_curve import epoch_seconds, resumable, summary_row, wtkit  # this folder is on sys.path

from wtkit.eval.run import report_path as rel  # reports and run settings name no machine path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data"
SCENES = {  # arm: (default-type scene, close-range-type scene)
    "control": (None, DATA / "close-range.yaml"),
    "pylons": (DATA / "scene-pylons.yaml", DATA / "close-range-pylons.yaml"),
    "transfer": (DATA / "scene-transfer.yaml", DATA / "close-range-transfer.yaml"),
    "detail": (DATA / "scene-detail.yaml", DATA / "close-range-detail.yaml"),
    "exposure": (DATA / "scene-exposure.yaml", DATA / "close-range-exposure.yaml"),
    "dry": (DATA / "scene-dry.yaml", DATA / "close-range-dry.yaml"),
    "framing": (DATA / "scene-framing.yaml", DATA / "close-range-framing.yaml"),
}
PARTS = (("default", 1000, 30), ("close", 500, 31))  # folder, images, seed (90 % train, 10 % val)
START = "start"  # the row of the starting weights
SITES = ("envA", "envB", "envC")


def generate(arm: str, workers: int) -> None:
    for (part, n, seed), scene in zip(PARTS, SCENES[arm], strict=True):
        out = DATA / "ablation" / arm / part
        if (out / "data.yaml").exists():
            continue
        config = ["--config", rel(scene)] if scene is not None else []
        wtkit("gen-data", "--out", rel(out), "--num-images", str(n), "--seed", str(seed), "--splits", "0.9,0.1,0",
              "--workers", str(workers), *config, "--resume")


def train(arm: str, runs: Path, weights: str, epochs: int) -> Path:
    run = runs / arm
    last = run / "weights" / "last.pt"
    if (run / "done").exists() or (last.exists() and not resumable(last)):
        (run / "done").write_text("finished\n")
        return last
    if last.exists():
        wtkit("train-detector", rel(last), "--resume", "--workers", "1")
    else:
        wtkit("train-detector", "--data", rel(DATA / f"ablation-{arm}.yaml"), "--weights", weights,
              "--hyp", rel(DATA / "hyp-continue.yaml"), "--freeze", "0", "--epochs", str(epochs), "--imgsz", "320",
              "--batch", "16", "--workers", "1", "--cache", "ram", "--patience", "0", "--close-mosaic", "2",
              "--project", rel(runs), "--name", arm, "--exist-ok")
    (run / "done").write_text("finished\n")
    return last


def score(arm: str, weights: str, real: Path, synthetic: Path, out: Path, runs: Path) -> dict:
    rows = {}
    for imgsz in (640, 320):
        path = out / f"{arm}_real_{imgsz}.json"
        preds = runs / "predictions" / f"{arm}_real_{imgsz}.json"
        if not path.exists():
            preds.parent.mkdir(parents=True, exist_ok=True)
            wtkit("eval", "--map", "--data", rel(real / "data.yaml"), "--weights", weights, "--imgsz", str(imgsz),
                  "--batch", "8", "--save-predictions", rel(preds), "--json-out", rel(path))
        rows[f"real_{imgsz}"] = summary_row(json.loads(path.read_text()))
        for site in SITES:
            site_path = out / f"{arm}_real_{imgsz}_{site}.json"
            if not site_path.exists():
                wtkit("eval", "--map", "--data", rel(real / "sites" / f"{site}.yaml"), "--predictions", rel(preds),
                      "--json-out", rel(site_path))
            rows[f"real_{imgsz}_{site}"] = summary_row(json.loads(site_path.read_text()))
        path = out / f"{arm}_synthetic_{imgsz}.json"
        if not path.exists():
            wtkit("eval", "--map", "--data", rel(synthetic / "data.yaml"), "--split", "test", "--weights", weights,
                  "--imgsz", str(imgsz), "--batch", "8", "--json-out", rel(path))
        rows[f"synthetic_{imgsz}"] = summary_row(json.loads(path.read_text()))
    return rows


def plot(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    arms = list(summary["arms"])
    panels = (("real_640", "real photographs, 640"), ("real_320", "real photographs, 320"),
              ("synthetic_320", "synthetic test split, 320"))
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True, sharey=True)
    x = np.arange(len(arms))
    for ax, (key, title) in zip(axes, panels, strict=True):
        for k, (metric, label) in enumerate((("map50", "all classes"), ("rotor_map50", "rotor"))):
            vals = [summary["arms"][a]["scores"][key][metric] for a in arms]
            bars = ax.bar(x + (k - 0.5) * 0.38, vals, 0.38, label=label)
            ax.bar_label(bars, fmt="%.3f", fontsize=7)
        ax.set_xticks(x, arms)
        ax.set_title(title)
        ax.set_ylim(0, 1)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("mAP50 (YOLOv5 protocol)")
    axes[0].legend(fontsize=8, loc="upper left")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--arm", action="append", choices=sorted(SCENES), help="arms to run (default: all, in order)")
    ap.add_argument("--weights", default="weights/wtkit-yolov5s-turbine.pt", help="starting weights")
    ap.add_argument("--real", type=Path, default=DATA / "wta", help="import-masks dataset of real photographs")
    ap.add_argument("--synthetic", type=Path, default=DATA / "test-seed1", help="synthetic dataset with a test split")
    ap.add_argument("--epochs", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2, help="gen-data rendering processes")
    ap.add_argument("--runs", type=Path, default=ROOT / "runs" / "ablation")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "scene-ablation")
    args = ap.parse_args()
    arms = args.arm or list(SCENES)
    for folder in (args.real, args.synthetic):
        if not (folder / "data.yaml").is_file():
            sys.exit(f"{folder}: no data.yaml (see the usage in this script's docstring)")
    args.out.mkdir(parents=True, exist_ok=True)
    summary_path = args.out / "ablation.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {"arms": {}}
    summary.update({"starting_weights": args.weights, "real": rel(args.real), "synthetic": rel(args.synthetic),
                    "epochs": args.epochs, "images": {p: n for p, n, _ in PARTS}, "seeds": {p: s for p, _, s in PARTS}})
    if START not in summary["arms"]:
        summary["arms"][START] = {"scores": score(START, args.weights, args.real, args.synthetic, args.out, args.runs)}
    for arm in arms:
        generate(arm, args.workers)
        last = train(arm, args.runs, args.weights, args.epochs)
        seconds, epochs = epoch_seconds(last.parent.parent)
        entry = summary["arms"].get(arm, {})
        entry.update({"scenes": [rel(s) if s else "default" for s in SCENES[arm]], "median_epoch_s": seconds,
                      "epochs_run": epochs, "train_s_estimate": round(seconds * epochs), "weights": rel(last)})
        entry["scores"] = score(arm, rel(last), args.real, args.synthetic, args.out, args.runs)
        summary["arms"][arm] = entry
        summary_path.write_text(json.dumps(summary, indent=2) + "\n")
    summary_path.write_text(json.dumps(summary, indent=2) + "\n")
    plot(summary, args.out / "ablation.png")


if __name__ == "__main__":
    main()
