"""onnxruntime vs PyTorch eager on CPU: batch-1 detector latency at 320 and 640.

Method: the shipped YOLOv5s turbine detector (``weights/wtkit-yolov5s-turbine.pt``; ``--random``
takes a BatchNorm-calibrated random YOLOv5s as ``bench_detect.py`` does) is exported with
``wtkit export`` at each size (fixed input ``[1, 3, S, S]``, opset 17). The same number of threads
is given to both runtimes (``torch.set_num_threads`` and onnxruntime's ``intra_op_num_threads``,
one inter-op thread). The raw forward pass (before NMS) is timed for PyTorch eager in both memory
formats (contiguous NCHW, and channels_last, the Detector's CPU default) and for onnxruntime on
``torch.rand`` input; then ``Detector.predict`` end to end (letterbox, forward, NMS) on a 640x480
image, PyTorch vs the fixed and the ``--dynamic`` ONNX export. Variants alternate in rounds
(``bench_detect.timed_interleaved``) so a change in machine load affects them alike; warm-ups,
then the median. Speed-up = PyTorch median / onnxruntime median (and the same of the minima, the
least disturbed rounds, which a busy machine changes least); with one thread, also the CPU time of
the calling thread per forward pass (both runtimes compute in the caller then), which waiting for a
core on a busy machine does not inflate. Outputs are compared as well
(raw and after NMS).

The int8 exports (``wtkit export --int8``: static QDQ quantisation, head kept float32) are timed in
the same rounds (``onnxruntime_int8`` raw, ``onnx_int8_detector_dynamic`` end to end). They are
calibrated on renders of the default scene (``gen-data --seed 11``, the train half) and, since
they are a different model, scored with ``wtkit eval --map`` on the other half beside the
checkpoint and the float32 export (``accuracy``: COCO mAP50 / mAP50-95 and YOLOv5 mAP50 per size).

Writes ``benchmarks/results/onnx.json`` (paths relative to the repository).

Usage: ``python benchmarks/bench_onnx.py [--repeats 30] [--threads N [N ...]] [--random] [--renders N] [--out PATH]``
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import repo_path, write_results  # noqa: E402  (paths relative to the repository)
from bench_detect import calibrated_model, stats, timed_interleaved  # noqa: E402

from wtkit.detect.export import export_detector_onnx  # noqa: E402
from wtkit.detect.infer import Detector  # noqa: E402
from wtkit.detect.onnx_backend import OnnxYOLOv5  # noqa: E402
from wtkit.detect.quantize import quantize_detector_onnx  # noqa: E402
from wtkit.detect.weights import load_model, save_checkpoint  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "weights" / "wtkit-yolov5s-turbine.pt"
TARGET_SPEEDUP = 1.5


def cpu_time_interleaved(fns: dict, repeats: int) -> dict[str, list[float]]:
    """CPU time (ms) of the calling thread per call, round-robin after one warm-up each.

    With one thread both runtimes compute in the caller, so this is their work without the time spent
    waiting for a core on a busy machine (which the wall-clock median includes).
    """
    for fn in fns.values():
        fn()
    out: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.thread_time()
            fn()
            out[name].append((time.thread_time() - t0) * 1000)
    return out


def wtkit_cli(*args: str) -> None:
    """Run a wtkit command in a subprocess (quiet unless it fails)."""
    proc = subprocess.run([sys.executable, "-m", "wtkit", *args], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"wtkit {' '.join(args)} failed:\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}")


def accuracy(data_yaml: Path, models: dict[str, Path], size: int, tmp: Path) -> dict:
    """``wtkit eval --map`` of each model on the test split at ``size``: COCO mAP50 / mAP50-95, YOLOv5 mAP50."""
    out = {}
    for name, weights in models.items():
        report = tmp / f"map_{name}_{size}.json"
        wtkit_cli("eval", "--map", "--data", str(data_yaml), "--split", "test", "--weights", str(weights),
                  "--imgsz", str(size), "--device", "cpu", "--json-out", str(report))
        r = json.loads(report.read_text())
        out[name] = {"coco_map50": round(r["coco"]["map50"], 4), "coco_map50_95": round(r["coco"]["map"], 4),
                     "yolo_map50": round(r["yolo"]["map50"], 4),
                     "per_class_coco_map50": {c: round(v["map50"], 4) for c, v in r["coco"]["per_class"].items()}}
    return out


def measure(size: int, weights: Path, model: torch.nn.Module, cl: torch.nn.Module, fixed, dynamic, int8_fixed,
            int8_dynamic, img: np.ndarray, warmup: int, repeats: int) -> dict:
    """Timings and differences at one input size with the current ``torch.get_num_threads()``."""
    backend = OnnxYOLOv5(fixed.path, imgsz=size, device="cpu")  # its session: torch.get_num_threads() threads
    session = backend._session()
    session8 = OnnxYOLOv5(int8_fixed.path, imgsz=size, device="cpu")._session()
    x = torch.rand(1, 3, size, size, generator=torch.Generator().manual_seed(size))
    x_np, x_cl = x.numpy(), x.contiguous(memory_format=torch.channels_last)
    with torch.inference_mode():
        forward = {
            "torch_eager_contiguous": lambda: model(x)[0],
            "torch_eager_channels_last": lambda: cl(x_cl)[0],
            "onnxruntime": lambda: session.run(None, {"images": x_np}),
            "onnxruntime_int8": lambda: session8.run(None, {"images": x_np}),
        }
        raw = timed_interleaved(forward, warmup, repeats)
        cpu = cpu_time_interleaved(forward, repeats) if torch.get_num_threads() == 1 else None
        ref = model(x)[0].numpy()
    got = session.run(None, {"images": x_np})[0]
    detectors = {
        "torch_detector": Detector(weights, imgsz=size, device="cpu"),
        "onnx_detector_fixed": Detector(fixed.path, imgsz=size, device="cpu"),
        "onnx_detector_dynamic": Detector(dynamic.path, imgsz=size, device="cpu"),
        "onnx_int8_detector_dynamic": Detector(int8_dynamic.path, imgsz=size, device="cpu"),
    }
    e2e = timed_interleaved({k: (lambda d=d: d.predict(img)) for k, d in detectors.items()}, warmup,
                            max(repeats // 2, 5))
    (want,), (have,) = detectors["torch_detector"].predict(img), detectors["onnx_detector_dynamic"].predict(img)
    entry: dict = {name: stats(ms) for name, ms in {**raw, **e2e}.items()}
    med = {name: statistics.median(ms) for name, ms in {**raw, **e2e}.items()}
    entry["speedup_vs_eager_contiguous"] = round(med["torch_eager_contiguous"] / med["onnxruntime"], 2)
    entry["speedup_vs_eager_channels_last"] = round(med["torch_eager_channels_last"] / med["onnxruntime"], 2)
    entry["int8_speedup_vs_eager_contiguous"] = round(med["torch_eager_contiguous"] / med["onnxruntime_int8"], 2)
    entry["int8_speedup_vs_eager_channels_last"] = round(
        med["torch_eager_channels_last"] / med["onnxruntime_int8"], 2)
    entry["int8_detector_speedup_dynamic"] = round(med["torch_detector"] / med["onnx_int8_detector_dynamic"], 2)
    low = {name: min(ms) for name, ms in {**raw, **e2e}.items()}  # best case: the least disturbed round
    entry["speedup_of_min_vs_eager_contiguous"] = round(low["torch_eager_contiguous"] / low["onnxruntime"], 2)
    entry["speedup_of_min_vs_eager_channels_last"] = round(low["torch_eager_channels_last"] / low["onnxruntime"], 2)
    if cpu is not None:
        entry["cpu_time_per_forward"] = {name: stats(ms) for name, ms in cpu.items()}
        mid = {name: statistics.median(ms) for name, ms in cpu.items()}
        entry["cpu_time_speedup_vs_eager_contiguous"] = round(mid["torch_eager_contiguous"] / mid["onnxruntime"], 2)
        entry["cpu_time_speedup_vs_eager_channels_last"] = round(
            mid["torch_eager_channels_last"] / mid["onnxruntime"], 2)
    entry["detector_speedup_fixed"] = round(med["torch_detector"] / med["onnx_detector_fixed"], 2)
    entry["detector_speedup_dynamic"] = round(med["torch_detector"] / med["onnx_detector_dynamic"], 2)
    entry["max_abs_diff_raw"] = {"boxes_px": float(np.abs(got[..., :4] - ref[..., :4]).max()),
                                 "scores": float(np.abs(got[..., 4:] - ref[..., 4:]).max())}
    same = len(want) == len(have)
    entry["after_nms_640x480"] = {
        "detections_torch": len(want),
        "detections_onnx": len(have),
        "max_conf_diff": float(np.abs(want.conf - have.conf).max()) if same and len(want) else None,
        "max_box_diff_px": float(np.abs(want.xyxy - have.xyxy).max()) if same and len(want) else None,
    }
    print(f"threads {torch.get_num_threads()} @{size}: eager {med['torch_eager_contiguous']:.1f} ms, channels_last "
          f"{med['torch_eager_channels_last']:.1f} ms, onnxruntime {med['onnxruntime']:.1f} ms "
          f"(x{entry['speedup_vs_eager_contiguous']} / x{entry['speedup_vs_eager_channels_last']}); "
          f"Detector.predict torch {med['torch_detector']:.1f} ms, onnx fixed {med['onnx_detector_fixed']:.1f} ms, "
          f"dynamic {med['onnx_detector_dynamic']:.1f} ms; int8 raw {med['onnxruntime_int8']:.1f} ms "
          f"(x{entry['int8_speedup_vs_eager_contiguous']}), Detector {med['onnx_int8_detector_dynamic']:.1f} ms",
          flush=True)
    return entry


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--threads", type=int, nargs="+", default=[os.cpu_count() or 1],
                        help="Thread counts to measure, each given to both runtimes alike.")
    parser.add_argument("--random", action="store_true", help="Random calibrated YOLOv5s (nc=80) instead.")
    parser.add_argument("--weights", type=Path, default=SHIPPED)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "onnx.json")
    parser.add_argument("--renders", type=int, default=160,
                        help="Images rendered for int8 calibration (half) and its accuracy check (half).")
    parser.add_argument("--note", action="append", default=[], help="Free-text note stored in the JSON.")
    args = parser.parse_args()

    import onnxruntime as ort

    load_before = os.getloadavg()
    img = (np.random.default_rng(0).random((480, 640, 3)) * 255).astype(np.uint8)
    results: dict[str, dict] = {}
    exports: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        if args.random:
            unfused = calibrated_model(80)
            weights = save_checkpoint(Path(tmp) / "random.pt", unfused, names=unfused.names, imgsz=640, half=False)
            model_desc = "yolov5s nc=80, random init, BatchNorm calibrated"
        else:
            weights = args.weights
            model_desc = f"{repo_path(weights)} (yolov5s, shipped turbine detector)"
        model = load_model(weights, device="cpu").fuse().eval()
        cl = copy.deepcopy(model).to(memory_format=torch.channels_last)
        renders = Path(tmp) / "renders"
        wtkit_cli("gen-data", "--out", str(renders), "--num-images", str(args.renders), "--seed", "11",
                  "--splits", "0.5,0,0.5")
        calib = sorted((renders / "images" / "train").iterdir())
        n_test = len(list((renders / "images" / "test").iterdir()))
        files, accuracy_rows = {}, {}
        for size in (320, 640):
            fixed = export_detector_onnx(weights, Path(tmp) / f"s{size}.onnx", imgsz=size)
            dynamic = export_detector_onnx(weights, Path(tmp) / f"s{size}_dynamic.onnx", imgsz=size, dynamic=True)
            int8_fixed = quantize_detector_onnx(fixed.path, calib, Path(tmp) / f"s{size}.int8.onnx")
            int8_dynamic = quantize_detector_onnx(dynamic.path, calib, Path(tmp) / f"s{size}_dynamic.int8.onnx")
            files[size] = (fixed, dynamic, int8_fixed, int8_dynamic)
            exports[f"{size}"] = {"onnx_mb": round(fixed.bytes / 1e6, 1), "export_s": round(fixed.seconds, 1),
                                  "check_diffs_fixed": fixed.diffs, "check_diffs_dynamic": dynamic.diffs,
                                  "int8_mb": round(int8_fixed.bytes / 1e6, 1),
                                  "int8_quantize_s": round(int8_fixed.seconds, 1),
                                  "int8_calibration_images": int8_fixed.calibration_images,
                                  "int8_vs_float32_fixed": int8_fixed.diffs}
            accuracy_rows[f"{size}"] = accuracy(renders / "data.yaml", {
                "pytorch": weights, "onnx_float32": dynamic.path, "onnx_int8": int8_dynamic.path}, size, Path(tmp))
            print(f"accuracy @{size}: {accuracy_rows[f'{size}']}", flush=True)
        for threads in args.threads:
            torch.set_num_threads(threads)
            results[f"threads_{threads}"] = {
                f"b1_{size}": measure(size, weights, model, cl, *files[size], img, args.warmup, args.repeats)
                for size in (320, 640)
            }
    report = {
        "model": model_desc,
        "method": f"{args.warmup} warm-ups then the median of {args.repeats} rounds (Detector.predict: "
                  f"{max(args.repeats // 2, 5)}), variants alternating round-robin; batch 1, float32, CPU; the same "
                  "thread count for both runtimes (torch.set_num_threads, onnxruntime intra_op_num_threads, one "
                  "inter-op thread); raw forward before NMS on torch.rand input; Detector.predict on a 640x480 "
                  "uint8 image (the fixed export pads the 4:3 letterbox to a square, the dynamic one runs it as is)",
        "machine": {
            "cpu": platform.processor() or platform.machine(),
            "cores": os.cpu_count(),
            "threads_measured": args.threads,
            "torch": torch.__version__,
            "onnxruntime": ort.__version__,
            "python": platform.python_version(),
            "loadavg_before": [round(v, 2) for v in load_before],
            "loadavg_after": [round(v, 2) for v in os.getloadavg()],
        },
        "exports": exports,
        "accuracy_test_renders": {"images": n_test, "calibration_images": exports["640"]["int8_calibration_images"],
                                  "by_size": accuracy_rows},
        "results": results,
        "target_speedup": TARGET_SPEEDUP,
        "meets_target_vs_eager_contiguous": all(
            r["speedup_vs_eager_contiguous"] >= TARGET_SPEEDUP for t in results.values() for r in t.values()),
        "meets_target_vs_eager_channels_last": all(
            r["speedup_vs_eager_channels_last"] >= TARGET_SPEEDUP for t in results.values() for r in t.values()),
        "int8_meets_target_vs_eager_contiguous": all(
            r["int8_speedup_vs_eager_contiguous"] >= TARGET_SPEEDUP for t in results.values() for r in t.values()),
        "int8_meets_target_vs_eager_channels_last": all(
            r["int8_speedup_vs_eager_channels_last"] >= TARGET_SPEEDUP for t in results.values() for r in t.values()),
        "notes": args.note,
    }
    write_results(args.out, report)
    print(f"wrote {repo_path(args.out)}")


if __name__ == "__main__":
    main()
