"""Learning curve of detector training on real photographs, scored on a held-out site.

Input: a dataset of ``wtkit import-masks --val-site S`` (``train`` = the photographs of the other
sites, ``val`` = site ``S``). The training sites' photographs are shuffled once (``--seed``); the
first ``--val-photos`` of them are the validation set that picks ``best.pt`` during training (the
held-out site is never seen before scoring), the others are the pool. Training set ``N`` is the
first ``N`` photographs of the pool (so the sets are nested); ``all`` is the whole pool.

Arms (``ARM:N,N,...``; N a number or ``all``):

- ``ft10``: from ``--weights`` (default the shipped synthetic model), first 10 layers frozen,
  ``data/hyp-finetune.yaml`` (the paper's transfer learning);
- ``ft0``: the same with nothing frozen;
- ``scratch``: random initialisation (``--weights scratch --cfg yolov5s``), nothing frozen, the
  default hyperparameters (with warmup).

Every run sees about the same number of training images: ``epochs = clamp(ceil(2400 / N), 30,
60)``. Each run is ``wtkit train-detector`` in its own folder under ``--runs``; a killed run is
resumed (``--resume``) when the script is started again, and finished runs are skipped. Each
``best.pt`` is scored on the held-out site with ``wtkit eval --map`` (imgsz ``--imgsz``), whose
report is written to ``--out/<arm>-n<N>.json``; ``--out/learning_curve.json`` gathers them with
the time per epoch (median of ``results.csv``), and ``--out/learning_curve.png`` plots them
beside the zero-shot score of the starting weights (``--out/zero_shot.json``).

Usage: ``python benchmarks/real_learning_curve.py --data data/wta-valC --arm ft10:10,25,50,100,all
--arm ft0:all --arm scratch:all [--runs runs/real/curve] [--out docs/real/curve]``
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml

from wtkit.data.yolo import IMAGE_SUFFIXES
from wtkit.eval.run import report_path as rel  # reports and run settings name no machine path

ROOT = Path(__file__).resolve().parent.parent
ARMS = ("ft10", "ft0", "scratch")
LABELS = {"ft10": "synthetic + freeze 10", "ft0": "synthetic + freeze 0", "scratch": "from scratch"}


def epochs_for(n: int) -> int:
    """Training epochs for ``n`` photographs: about 2,400 images seen, 30 to 60 epochs."""
    return min(60, max(30, math.ceil(2400 / n)))


def parse_arm(text: str) -> tuple[str, list[str]]:
    arm, _, sizes = text.partition(":")
    if arm not in ARMS or not sizes:
        raise SystemExit(f"--arm {text!r}: expected ARM:N,N,... with ARM one of {', '.join(ARMS)}")
    out = []
    for s in sizes.split(","):
        if s != "all" and not (s.isdigit() and int(s) > 0):
            raise SystemExit(f"--arm {text!r}: size {s!r} is not a positive number or 'all'")
        out.append(s)
    return arm, out


def write_lists(dataset: Path, lists: Path, val_photos: int, seed: int) -> tuple[list[str], list[str], str]:
    """The shuffled pool and validation photographs (paths relative to ``lists``), and the held-out site."""
    images = sorted(p for p in (dataset / "images" / "train").iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if len(images) <= val_photos:
        raise SystemExit(f"{dataset}/images/train: {len(images)} photographs, need more than --val-photos {val_photos}")
    order = np.random.default_rng(seed).permutation(len(images))
    names = [os.path.relpath(images[i], lists) for i in order]
    site = yaml.safe_load((dataset / "import.yaml").read_text()).get("val_site") or "val"
    return names[val_photos:], names[:val_photos], site


def data_yaml(lists: Path, names: list[str], key: str, pool: list[str], val: list[str]) -> Path:
    (lists / f"train_{key}.txt").write_text("".join(p + "\n" for p in pool))
    (lists / "val.txt").write_text("".join(p + "\n" for p in val))
    path = lists / f"data_{key}.yaml"
    path.write_text(yaml.safe_dump({"path": ".", "train": f"train_{key}.txt", "val": "val.txt",
                                    "nc": len(names), "names": names}, sort_keys=False))
    return path


def wtkit(*args: str) -> None:
    exe = Path(sys.executable).with_name("wtkit")  # the console script of this interpreter's environment
    cmd = [str(exe), *args] if exe.exists() else [sys.executable, "-m", "wtkit", *args]
    print("+ wtkit", " ".join(args), flush=True)
    subprocess.run(cmd, check=True)


def resumable(last: Path) -> bool:
    """Whether ``last.pt`` still holds the training state (a run that was stopped before its end)."""
    import torch

    return "train_state" in torch.load(last, map_location="cpu", weights_only=True)


def train(arm: str, key: str, n: int, data: Path, runs: Path, weights: str, imgsz: int, batch: int) -> Path:
    run = runs / f"{arm}-n{key}"
    last, best = run / "weights" / "last.pt", run / "weights" / "best.pt"
    if (run / "done").exists():
        return best
    if last.exists() and not resumable(last):  # finished (the trainer strips the state at the end)
        (run / "done").write_text("finished\n")
        return best
    if last.exists():
        wtkit("train-detector", str(last), "--resume", "--workers", "1")
    else:
        init = ["--weights", weights, "--freeze", "10" if arm == "ft10" else "0"]
        if arm == "scratch":
            init = ["--weights", "scratch", "--cfg", "yolov5s", "--freeze", "0"]
        else:
            init += ["--hyp", rel(ROOT / "data" / "hyp-finetune.yaml")]
        wtkit("train-detector", "--data", rel(data), *init, "--imgsz", str(imgsz), "--epochs", str(epochs_for(n)),
              "--batch", str(batch), "--workers", "1", "--cache", "ram", "--patience", "0", "--close-mosaic", "5",
              "--project", rel(runs), "--name", run.name, "--exist-ok")
    (run / "done").write_text("finished\n")
    return best


def score(weights: Path, dataset: Path, out: Path, imgsz: int) -> dict:
    if not out.exists():
        wtkit("eval", "--map", "--data", rel(dataset / "data.yaml"), "--split", "val", "--weights", rel(weights),
              "--imgsz", str(imgsz), "--batch", "8", "--device", "cpu", "--json-out", str(out))
    return json.loads(out.read_text())


def summary_row(report: dict) -> dict:
    y, c = report["yolo"], report["coco"]
    return {"map50": y["map50"], "map50_95": y["map"], **{f"{k}_map50": v["map50"] for k, v in y["per_class"].items()},
            "coco_ap50": c["map50"], "coco_ap": c["map"], "coco_ap_small": c["map_small"],
            "coco_ap_large": c["map_large"]}


def epoch_seconds(run: Path) -> tuple[float, int]:
    with open(run / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return statistics.median(float(r["time/epoch_s"]) for r in rows), len(rows)


def plot(rows: list[dict], zero: dict, site: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for ax, key, title in ((axes[0], "map50", "all classes"), (axes[1], "rotor_map50", "rotor")):
        for arm, style in (("ft10", "o-"), ("ft0", "s--"), ("scratch", "^:")):
            pts = sorted((r["photos"], r[key]) for r in rows if r["arm"] == arm)
            if pts:
                ax.plot(*zip(*pts, strict=True), style, label=LABELS[arm])
        ax.axhline(zero[key], color="grey", lw=1, label="synthetic, zero-shot")
        ax.set_xscale("log")
        ticks = sorted({r["photos"] for r in rows})
        ax.set_xticks(ticks, [str(t) for t in ticks], rotation=45)
        ax.minorticks_off()
        ax.set_xlabel("training photographs")
        ax.set_ylabel(f"mAP50 on {site} (held out)")
        ax.set_title(title)
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, required=True, help="dataset folder of import-masks --val-site S")
    ap.add_argument("--arm", action="append", type=parse_arm, required=True)
    ap.add_argument("--weights", default="weights/wtkit-yolov5s-turbine.pt")
    ap.add_argument("--runs", type=Path, default=Path("runs/real/curve"))
    ap.add_argument("--out", type=Path, default=Path("docs/real/curve"))
    ap.add_argument("--val-photos", type=int, default=17)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--imgsz", type=int, default=640)
    ap.add_argument("--batch", type=int, default=16)
    a = ap.parse_args()

    lists = a.runs / "lists"
    lists.mkdir(parents=True, exist_ok=True)
    a.out.mkdir(parents=True, exist_ok=True)
    names = yaml.safe_load((a.data / "data.yaml").read_text())["names"]
    pool, val, site = write_lists(a.data, lists, a.val_photos, a.seed)
    zero = summary_row(score(Path(a.weights), a.data, a.out / "zero_shot.json", a.imgsz))
    rows = []
    for arm, sizes in a.arm:
        for s in sizes:
            n = len(pool) if s == "all" else int(s)
            if n > len(pool):
                raise SystemExit(f"--arm {arm}: {n} photographs asked, the pool has {len(pool)}")
            key = "all" if s == "all" else str(n)
            data = data_yaml(lists, names, key, pool[:n], val)
            best = train(arm, key, n, data, a.runs, a.weights, a.imgsz, a.batch)
            report = score(best, a.data, a.out / f"{arm}-n{key}.json", a.imgsz)
            sec, epochs = epoch_seconds(best.parent.parent)
            rows.append({"arm": arm, "photos": n, "epochs": epochs, "epoch_s_median": round(sec, 1),
                         **summary_row(report)})
            result = {"held_out_site": site, "pool": len(pool), "val_photos": len(val), "seed": a.seed,
                      "imgsz": a.imgsz, "weights": a.weights, "protocol": "best.pt by mAP on the val photos "
                      "of the training sites; scored on the held-out site (YOLOv5 protocol; coco_* COCO)",
                      "zero_shot": zero, "runs": rows}
            tmp = a.out / "learning_curve.json.tmp"
            tmp.write_text(json.dumps(result, indent=1) + "\n")
            tmp.replace(a.out / "learning_curve.json")
            plot(rows, zero, site, a.out / "learning_curve.png")


if __name__ == "__main__":
    main()
