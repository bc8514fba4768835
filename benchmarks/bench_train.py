"""Training throughput on this machine: compute (forward + loss + backward + clip + SGD step) and data loading.

Measures YOLOv5s (nc=3) at batch 16 for imgsz 320 and 640, ``--freeze 10`` and ``--freeze 0``, the same
settings as the reference's measurement (``../shared/reference/yolov5.md``, "Measured here": 0.9 s per
iteration frozen and 1.45 s unfrozen at 320). Synthetic images with 4 boxes each; 2 warm-up
iterations, then the median of N. ``compute`` is channels-last (NHWC model and input), as the
trainer runs on CPU; ``compute_contiguous`` the default layout, timed alternately with it. The
data-loading part iterates the real training DataLoader (mosaic, affine, albumentations, HSV,
flips) over a rendered dataset without any model.

Usage::

    python benchmarks/bench_train.py [--data DATA.yaml] [--iters 6] [--out benchmarks/results/train.json]

Without ``--data`` a 48-image 640x480 dataset is rendered into a temporary folder first.
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch
from _results import write_results  # paths relative to the repository
from bench_detect import timed_interleaved  # the round-robin timer (this folder is on sys.path)

from wtkit.data.yolo import list_images, load_data_yaml
from wtkit.detect.model import YOLOv5
from wtkit.detect.weights import freeze
from wtkit.training.dataset import YoloDataset, make_loader
from wtkit.training.engine import CLIP_NORM
from wtkit.training.hyp import Hyp
from wtkit.training.loss import YoloLoss
from wtkit.training.optim import build_optimizer
from wtkit.training.setup import frozen_prefixes, set_train_mode

REFERENCE_S_PER_ITER = {"320_freeze10": 0.897, "320_freeze0": 1.454}  # median of the reference's runs


def _targets(batch: int, rng: torch.Generator) -> torch.Tensor:
    rows = []
    for i in range(batch):
        for _ in range(4):
            wh = torch.rand(2, generator=rng) * 0.3 + 0.05
            xy = torch.rand(2, generator=rng) * (1 - wh) + wh / 2
            rows.append([i, int(torch.randint(0, 3, (1,), generator=rng)), *xy.tolist(), *wh.tolist()])
    return torch.tensor(rows)


def _setup(imgsz: int, n_freeze: int, batch: int, fmt: torch.memory_format) -> tuple:
    torch.manual_seed(0)
    model = YOLOv5("s", nc=3).to(memory_format=fmt)
    frozen = freeze(model, n_freeze) if n_freeze else []
    hyp = Hyp()
    loss_fn = YoloLoss(model.anchors, 3, hyp, imgsz)
    opt = build_optimizer(model, hyp, batch)
    set_train_mode(model, frozen_prefixes(n_freeze))
    return model, frozen, loss_fn, opt


def bench_compute(imgsz: int, n_freeze: int, batch: int, iters: int, warmup: int = 2) -> list[dict]:
    """Seconds per training iteration (median) of YOLOv5s nc=3 on synthetic data.

    Two memory layouts, timed alternately so that a change of machine load affects both alike:
    channels-last (NHWC model and input, as ``wtkit train-detector`` trains on CPU) and contiguous.
    """
    rng = torch.Generator().manual_seed(0)
    x = torch.rand(batch, 3, imgsz, imgsz, generator=rng)
    targets = _targets(batch, rng)
    layouts = {"channels_last": torch.channels_last, "contiguous": torch.contiguous_format}
    setups = {name: _setup(imgsz, n_freeze, batch, fmt) for name, fmt in layouts.items()}
    inputs = {name: x.contiguous(memory_format=fmt) for name, fmt in layouts.items()}

    def step(name: str) -> None:
        model, _, loss_fn, opt = setups[name]
        opt.zero_grad(set_to_none=True)
        loss, _ = loss_fn(model(inputs[name]), targets)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), CLIP_NORM)
        opt.step()

    ms = timed_interleaved({name: functools.partial(step, name) for name in layouts}, warmup, iters)
    times = {name: [t / 1000 for t in ts] for name, ts in ms.items()}
    out = []
    for name, ts in times.items():
        med = statistics.median(ts)
        out.append({
            "imgsz": imgsz, "batch": batch, "freeze": n_freeze, "frozen_tensors": len(setups[name][1]),
            "memory_format": name, "s_per_iter_median": round(med, 4), "s_per_iter_min": round(min(ts), 4),
            "s_per_iter_max": round(max(ts), 4), "images_per_s": round(batch / med, 2), "iters": iters,
        })
    return out


def bench_loader(images: list[Path], imgsz: int, batch: int, workers: int, batches: int) -> dict:
    """Training DataLoader images/s (all augmentations, no model), after one warm-up batch."""
    ds = YoloDataset(images, 3, imgsz, Hyp(), augment=True, seed=0, workers=max(workers, 1))
    loader = make_loader(ds, batch, workers, shuffle=True, seed=0)
    it = iter(loader)
    next(it)
    t0 = time.perf_counter()
    n = 0
    for _ in range(batches):
        try:
            imgs, _, _ = next(it)
        except StopIteration:
            it = iter(loader)
            imgs, _, _ = next(it)
        n += imgs.shape[0]
    dt = time.perf_counter() - t0
    return {"imgsz": imgsz, "batch": batch, "workers": workers, "images_per_s": round(n / dt, 2), "images": n}


def _dataset(path: str | None, tmp: str) -> Path:
    if path:
        return Path(path)
    from wtkit.data.genconfig import load_gen_config
    from wtkit.data.generate import generate_dataset

    cfg = load_gen_config(None, {"num_images": 48, "seed": 0, "splits": (1.0, 0.0, 0.0)})
    generate_dataset(cfg, Path(tmp) / "ds", workers=2)
    return Path(tmp) / "ds" / "data.yaml"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", help="data.yaml for the loader benchmark (default: render 48 images)")
    ap.add_argument("--iters", type=int, default=6, help="timed iterations per compute setting")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "train.json"))
    args = ap.parse_args(argv)
    load_before = os.getloadavg()
    t_start = time.perf_counter()
    compute = []
    contiguous = []
    for imgsz in (320, 640):
        for n_freeze in (10, 0):
            cl, contig = bench_compute(imgsz, n_freeze, args.batch, args.iters)
            print(cl, contig, sep="\n", flush=True)
            compute.append(cl)
            contiguous.append(contig)
    with tempfile.TemporaryDirectory() as tmp:
        spec = load_data_yaml(_dataset(args.data, tmp))
        images = list_images(spec, "train")
        loader = []
        for imgsz in (320, 640):
            for workers in (0, 2):
                r = bench_loader(images, imgsz, args.batch, workers, batches=6)
                print(r, flush=True)
                loader.append(r)
    by = {(r["imgsz"], r["freeze"]): r for r in compute}
    summary = {}
    for imgsz in (320, 640):
        f10, f0 = by[(imgsz, 10)], by[(imgsz, 0)]
        summary[f"speedup_freeze10_vs_0_at_{imgsz}"] = round(f0["s_per_iter_median"] / f10["s_per_iter_median"], 3)
    for r in contiguous:
        cl = by[(r["imgsz"], r["freeze"])]["s_per_iter_median"]
        summary[f"channels_last_speedup_{r['imgsz']}_freeze{r['freeze']}"] = round(r["s_per_iter_median"] / cl, 3)
    for key, ref in REFERENCE_S_PER_ITER.items():
        imgsz, fr = key.split("_freeze")
        ours = by[(int(imgsz), int(fr))]["s_per_iter_median"]
        summary[f"reference_over_ours_{key}"] = round(ref / ours, 3)
    out = {
        "benchmark": "train",
        "model": "yolov5s nc=3",
        "device": "cpu",
        "cpu": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        "python": sys.version.split()[0],
        "loadavg_before": [round(v, 2) for v in load_before],
        "loadavg_after": [round(v, 2) for v in os.getloadavg()],
        "reference_s_per_iter": REFERENCE_S_PER_ITER,
        "compute": compute,
        "compute_contiguous": contiguous,
        "dataloader": loader,
        "summary": summary,
        "seconds": round(time.perf_counter() - t_start, 1),
    }
    write_results(args.out, out)
    print(f"wrote {args.out}: {summary}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
