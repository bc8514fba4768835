"""Detector speed on CPU: batch-1 latency at 320 and 640, batch-8 throughput, per execution variant.

Method (as the reference measurement it is compared with): YOLOv5s, seed 0, BatchNorm statistics
calibrated on one random batch (a fresh model's activations vanish into slow denormals otherwise),
fused, eval, float32, ``torch.inference_mode``, ``torch.rand`` input, threads = CPU cores; warm-up,
then the median of repeated forward passes (NMS excluded). The ``compiled`` variant is
``torch.compile`` (inductor, frozen weights) of the channels_last model; its first call per shape
(the compilation) is reported apart and excluded from the timings. The end-to-end
``Detector.predict`` (letterbox + model + NMS on a 640×480 uint8 image) is timed eager and
compiled. Writes ``benchmarks/results/detect.json``.

Usage: ``python benchmarks/bench_detect.py [--repeats 20] [--nc 80] [--out PATH]``
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from _results import write_results  # paths relative to the repository (this folder is on sys.path)

from wtkit.detect.infer import Detector
from wtkit.detect.model import YOLOv5
from wtkit.detect.weights import save_checkpoint

REFERENCE_MS = {"320": 32.2, "640": 114.6}  # reference's batch-1 medians on a like machine (mean of 2 runs)


def calibrated_model(nc: int) -> YOLOv5:
    """YOLOv5s (unfused, eval) with BatchNorm running statistics taken from one random batch."""
    torch.manual_seed(0)
    return YOLOv5("s", nc=nc).calibrate_batchnorm(torch.rand(2, 3, 320, 320))


def timed(fn: Callable[[], object], warmup: int, repeats: int) -> list[float]:
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1000)
    return out


def timed_interleaved(fns: dict[str, Callable[[], object]], warmup: int, repeats: int) -> dict[str, list[float]]:
    """Time several functions round-robin, so a change in machine load affects them alike."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    out: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            out[name].append((time.perf_counter() - t0) * 1000)
    return out


def variants(model: YOLOv5) -> dict[str, Callable[[torch.Tensor], torch.Tensor]]:
    """Execution variants to compare; each maps an NCHW float batch to the decoded output."""
    eager = model

    def run_eager(x: torch.Tensor) -> torch.Tensor:
        return eager(x)[0]

    cl = copy.deepcopy(model).to(memory_format=torch.channels_last)

    def run_cl(x: torch.Tensor) -> torch.Tensor:
        return cl(x.contiguous(memory_format=torch.channels_last))[0]

    compiled = torch.compile(copy.deepcopy(cl), dynamic=False, options={"freezing": True})

    def run_compiled(x: torch.Tensor) -> torch.Tensor:
        return compiled(x.contiguous(memory_format=torch.channels_last))[0]

    return {"contiguous": run_eager, "channels_last": run_cl, "compiled": run_compiled}


def stats(ms: list[float]) -> dict[str, float]:
    return {"median_ms": round(statistics.median(ms), 2), "min_ms": round(min(ms), 2), "max_ms": round(max(ms), 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--nc", type=int, default=80)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "detect.json")
    parser.add_argument("--note", action="append", default=[], help="Free-text note stored in the JSON.")
    args = parser.parse_args()

    cores = os.cpu_count() or 1
    torch.set_num_threads(cores)
    load_before = os.getloadavg()
    unfused = calibrated_model(args.nc)
    model = copy.deepcopy(unfused).fuse()
    fns = variants(model)
    results: dict[str, dict] = {name: {} for name in fns}
    compile_s: dict[str, float] = {}
    max_abs_diff: dict[str, float] = {}
    with torch.inference_mode():
        for batch, size in ((1, 320), (1, 640), (8, 320), (8, 640)):
            x = torch.rand(batch, 3, size, size)
            t0 = time.perf_counter()
            out_compiled = fns["compiled"](x)  # first call of a shape: compilation
            compile_s[f"b{batch}_{size}"] = round(time.perf_counter() - t0, 1)
            max_abs_diff[f"b{batch}_{size}"] = float((out_compiled - fns["channels_last"](x)).abs().max())
            repeats = args.repeats if batch == 1 else max(args.repeats // 4, 3)
            timings = timed_interleaved({k: (lambda f=f, x=x: f(x)) for k, f in fns.items()},
                                        args.warmup if batch == 1 else 1, repeats)
            for name, ms in timings.items():
                entry = stats(ms)
                if batch > 1:
                    entry["images_per_s"] = round(batch * 1000 / statistics.median(ms), 1)
                results[name][f"b{batch}_{size}"] = entry
            print(f"batch {batch} @{size}:", {k: results[k][f"b{batch}_{size}"]["median_ms"] for k in fns})

    # end to end through the public API, as a user gets it: checkpoint → load, fuse, CPU defaults
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = save_checkpoint(Path(tmp) / "bench.pt", unfused, names=unfused.names, imgsz=640, half=False)
        detector = Detector(ckpt, imgsz=640, conf=0.25, device="cpu")
    img = (np.random.default_rng(0).random((480, 640, 3)) * 255).astype(np.uint8)
    e2e = stats(timed(lambda: detector.predict(img), args.warmup, args.repeats))
    print("detector.predict 640x480 @640", json.dumps(e2e))
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = save_checkpoint(Path(tmp) / "bench.pt", unfused, names=unfused.names, imgsz=640, half=False)
        fast = Detector(ckpt, imgsz=640, conf=0.25, device="cpu", compile=True)
    e2e_compiled = stats(timed(lambda: fast.predict(img), args.warmup, args.repeats))
    print("detector.predict 640x480 @640 compiled", json.dumps(e2e_compiled))

    best = min(results, key=lambda k: results[k]["b1_640"]["median_ms"] + results[k]["b1_320"]["median_ms"])
    speedup = {
        size: round(REFERENCE_MS[size] / results[best][f"b1_{size}"]["median_ms"], 2) for size in REFERENCE_MS
    }
    speedup_eager = {
        size: round(REFERENCE_MS[size] / results["channels_last"][f"b1_{size}"]["median_ms"], 2)
        for size in REFERENCE_MS
    }
    report = {
        "model": f"yolov5s nc={args.nc}, fused, float32, eval, torch.inference_mode, BN calibrated",
        "method": f"{args.warmup} warm-ups then median of {args.repeats} (batch 8: median of "
                  f"{max(args.repeats // 4, 3)}), variants timed round-robin; torch.rand input; "
                  "NMS excluded except in detector_predict",
        "machine": {
            "cpu": platform.processor() or platform.machine(),
            "cores": cores,
            "torch_threads": torch.get_num_threads(),
            "torch": torch.__version__,
            "python": platform.python_version(),
            "loadavg_before": [round(v, 2) for v in load_before],
            "loadavg_after": [round(v, 2) for v in os.getloadavg()],
        },
        "variants": results,
        "best_variant": best,
        "detector_predict_640x480_at_640": {**e2e, "channels_last": detector.channels_last},
        "detector_predict_640x480_at_640_compiled": {**e2e_compiled, "compiled": fast.compiled},
        "compiled_first_call_s": compile_s,
        "compiled_max_abs_diff_vs_eager": max_abs_diff,
        "reference_b1_ms": REFERENCE_MS,
        "speedup_vs_reference_b1": speedup,
        "speedup_vs_reference_b1_eager_channels_last": speedup_eager,
        "channels_last_speedup": {
            key: round(results["contiguous"][key]["median_ms"] / results["channels_last"][key]["median_ms"], 2)
            for key in results["contiguous"]
        },
        "notes": args.note,
    }
    write_results(args.out, report)
    print(f"wrote {args.out}: best {best}, speed-up vs reference {speedup}")


if __name__ == "__main__":
    main()
