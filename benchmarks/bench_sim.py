"""Per-image cost of ``Simulator.render`` split by stage, against the bare ``getCameraImage``.

Writes ``benchmarks/results/sim.json``: mean and median milliseconds of world building, the
pybullet render, background/haze compositing, amodal labels and sensor effects at the given
resolution (wall clock), the share of ``render()`` spent outside ``getCameraImage`` and world building
(wall clock and CPU time: each world is built and rendered bare a second time for the CPU figure), the
resident memory before and after (the world is rebuilt for every image, so it must not grow),
and the machine load (``os.getloadavg``), since the machine may be shared.

Usage: ``python benchmarks/bench_sim.py [--num-images 100] [--resolution 640x480]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
from _results import write_results  # paths relative to the repository (this folder is on sys.path)

RESULTS = Path(__file__).resolve().parent / "results" / "sim.json"


def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-images", type=int, default=100)
    ap.add_argument("--resolution", default="640x480")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    width, height = (int(v) for v in args.resolution.lower().split("x"))

    from wtkit.sim import SceneConfig, Simulator, sample_scene

    cfg = SceneConfig()
    load_before = os.getloadavg()
    rss0 = _rss_mb()
    t0 = time.perf_counter()
    sim = Simulator(cfg, width, height)
    start_s = time.perf_counter() - t0
    params = [
        sample_scene(np.random.default_rng([args.seed, i]), cfg, width, height)
        for i in range(args.num_images)
    ]
    for prm in params[:5]:  # warm the unit-shape library
        sim.render(prm)
    rss_warm = _rss_mb()
    stages: dict[str, list[float]] = {}
    raw_render: list[float] = []
    cpu_render: list[float] = []
    cpu_raw: list[float] = []
    for prm in params:
        c0 = time.process_time()
        frame = sim.render(prm)
        cpu_render.append((time.process_time() - c0) * 1000)
        for k, v in frame.timings.items():
            stages.setdefault(k, []).append(v * 1000)
        t1 = time.perf_counter()
        sim.camera_image(prm.camera)  # the bare call on the same world
        raw_render.append((time.perf_counter() - t1) * 1000)
        c0 = time.process_time()
        sim.build(prm)
        sim.camera_image(prm.camera)
        cpu_raw.append((time.process_time() - c0) * 1000)
    rss_end = _rss_mb()
    sim.close()

    def stats(v: list[float]) -> dict[str, float]:
        return {
            "mean_ms": round(float(np.mean(v)), 2),
            "median_ms": round(float(np.median(v)), 2),
            "p90_ms": round(float(np.percentile(v, 90)), 2),
        }

    total = float(np.mean(stages["total"]))
    extra = float(np.mean([stages[k] for k in ("post", "labels", "effects")], axis=1).sum())
    raw = float(np.mean(stages["build"])) + float(np.mean(raw_render))
    result = {
        "resolution": [width, height],
        "images": args.num_images,
        "simulator_start_s": round(start_s, 3),
        "stages": {k: stats(v) for k, v in stages.items()},
        "bare_get_camera_image": stats(raw_render),
        "outside_render_and_build_ms": round(extra, 2),
        "raw_over_render_ratio": round(raw / total, 3),
        "cpu": {
            "note": "CPU ms per image (load-independent): render() vs build + bare getCameraImage",
            "render_ms": round(float(np.mean(cpu_render)), 2),
            "build_and_get_camera_image_ms": round(float(np.mean(cpu_raw)), 2),
            "outside_ms": round(float(np.mean(cpu_render) - np.mean(cpu_raw)), 2),
            "raw_over_render_ratio": round(float(np.mean(cpu_raw) / np.mean(cpu_render)), 3),
        },
        "rss_mb": {
            "before_simulator": round(rss0, 1),
            "after_warmup": round(rss_warm, 1),
            "after_all": round(rss_end, 1),
        },
        "loadavg_before": [round(v, 2) for v in load_before],
        "loadavg_after": [round(v, 2) for v in os.getloadavg()],
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
    }
    write_results(RESULTS, result)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
