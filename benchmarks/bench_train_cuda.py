"""A short CUDA training run of ``wtkit train-detector``: training images/s with ``--freeze 10`` and ``--freeze 0``.

Writes ``benchmarks/results/train_cuda.json``. Renders a dataset with ``gen-data`` (``--num-images``,
640x480, all CPU cores), then trains YOLOv5s from the shipped detector (same classes, so no download)
for ``--epochs`` epochs twice, frozen backbone and everything trainable, through the same
``wtkit.training.train`` call as the command (AMP and the CUDA data path included). Reported per run:
the trainer's own training images/s per epoch (``time/train_img_per_s``, validation excluded), the
median over the epochs after the first (cuDNN autotuning and worker start-up fall in epoch 1), the
wall time and the peak CUDA memory. The CPU path (``--device cpu``) exists for checking this script
on a machine without a GPU; the numbers of interest are CUDA's.

Usage: ``python benchmarks/bench_train_cuda.py [--device cuda:0] [--num-images 400] [--epochs 3]
[--imgsz 640] [--batch 32] [--workers 8] [--out benchmarks/results/train_cuda.json]``
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

from _results import write_results  # paths relative to the repository (this folder is on sys.path)

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).resolve().parent / "results" / "train_cuda.json"
WEIGHTS = ROOT / "weights" / "wtkit-yolov5s-turbine.pt"


def _dataset(tmp: Path, num_images: int, workers: int) -> Path:
    from wtkit.data.genconfig import load_gen_config
    from wtkit.data.generate import generate_dataset

    cfg = load_gen_config(None, {"num_images": num_images, "seed": 0, "splits": (0.9, 0.1, 0.0)})
    generate_dataset(cfg, tmp / "ds", workers=workers)
    return tmp / "ds" / "data.yaml"


def _run(data: Path, tmp: Path, freeze: int, args: argparse.Namespace) -> dict:
    import torch

    from wtkit.training import TrainConfig, train

    cuda = args.device.startswith("cuda")
    if cuda:
        torch.cuda.reset_peak_memory_stats()
    t0 = time.perf_counter()
    result = train(
        TrainConfig(
            data=str(data),
            weights=str(args.weights),
            epochs=args.epochs,
            imgsz=args.imgsz,
            batch=args.batch,
            freeze=freeze,
            device=args.device,
            workers=args.workers,
            project=str(tmp / "runs"),
            name=f"freeze{freeze}",
            patience=0,
            close_mosaic=0,
            plots=False,
            tensorboard=False,
        )
    )
    wall = time.perf_counter() - t0
    per_epoch = [float(row["time/train_img_per_s"]) for row in result.history]
    steady = per_epoch[1:] or per_epoch
    return {
        "freeze": freeze,
        "epochs": result.epochs_completed,
        "train_images_per_s_by_epoch": [round(v, 1) for v in per_epoch],
        "train_images_per_s": round(statistics.median(steady), 1),
        "epoch_s_by_epoch": [round(float(row["time/epoch_s"]), 2) for row in result.history],
        "wall_s": round(wall, 1),
        "peak_cuda_memory_gib": round(torch.cuda.max_memory_allocated() / 2**30, 2) if cuda else None,
        "val_map50_last": round(float(result.metrics.get("map50", 0.0)), 4),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0", help="cuda, cuda:N (or cpu, to check the script)")
    ap.add_argument("--num-images", type=int, default=400)
    ap.add_argument("--epochs", type=int, default=3)
    ap.add_argument("--imgsz", type=int, default=640)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--workers", type=int, default=min(8, os.cpu_count() or 1))
    ap.add_argument("--weights", default=str(WEIGHTS))
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args(argv)
    import torch

    if args.device.startswith("cuda") and not torch.cuda.is_available():
        print(f"--device {args.device}: no CUDA device on this machine (torch {torch.__version__})", file=sys.stderr)
        return 2

    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        t0 = time.perf_counter()
        data = _dataset(tmp, args.num_images, os.cpu_count() or 1)
        gen_s = time.perf_counter() - t0
        runs = [_run(data, tmp, freeze, args) for freeze in (10, 0)]
    f10, f0 = runs
    cuda = args.device.startswith("cuda")
    out = {
        "benchmark": "train_cuda",
        "model": "yolov5s nc=3 (from the shipped detector)",
        "device": args.device,
        "device_name": torch.cuda.get_device_name(args.device) if cuda else platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "torch": torch.__version__,
        "python": sys.version.split()[0],
        "dataset": {"images": args.num_images, "resolution": "640x480", "gen_data_s": round(gen_s, 1)},
        "imgsz": args.imgsz,
        "batch": args.batch,
        "workers": args.workers,
        "runs": runs,
        "speedup_freeze10_vs_0": round(f10["train_images_per_s"] / max(f0["train_images_per_s"], 1e-9), 3),
        "seconds": round(time.perf_counter() - t_start, 1),
    }
    write_results(args.out, out)
    print(f"wrote {args.out}: freeze 10 {f10['train_images_per_s']} img/s, freeze 0 {f0['train_images_per_s']} img/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
