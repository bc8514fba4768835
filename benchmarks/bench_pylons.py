"""Cost of power lines in a rendered image: ``Simulator.render`` with and without the line.

Writes ``benchmarks/results/pylons.json``. The scenes are those of ``data/scene-pylons.yaml`` with
``pylons.prob`` 1 and no offshore scene, so every image has a line (a scene keeps its line when no
pylon could stand clear of the turbines: those are counted). Each scene is rendered twice, with its
line and with ``pylons=None``, alternating which comes first; the CPU time per image
(``process_time``, the figure that does not depend on the machine's load) and the wall time are
recorded, with the segments drawn per image.

Usage: ``python benchmarks/bench_pylons.py [--num-images 100] [--resolution 640x480]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path

import numpy as np
from _results import ROOT, write_results  # paths relative to the repository (this folder is on sys.path)

RESULTS = Path(__file__).resolve().parent / "results" / "pylons.json"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-images", type=int, default=100)
    ap.add_argument("--resolution", default="640x480")
    args = ap.parse_args()
    width, height = (int(v) for v in args.resolution.lower().split("x"))

    from wtkit.sim import Simulator, load_scene_config, sample_scene
    from wtkit.sim.pylons import segments

    cfg = load_scene_config(ROOT / "data" / "scene-pylons.yaml",
                            {"pylons.prob": 1.0, "environment.offshore_prob": 0.0})
    params = [sample_scene(np.random.default_rng([0, i]), cfg, width, height) for i in range(args.num_images)]
    lines = [p for p in params if p.pylons is not None]
    cpu = {"with": [], "without": []}
    wall = {"with": [], "without": []}
    with Simulator(cfg, width, height) as sim:
        for prm in lines[:3]:  # warm the unit-shape library
            sim.render(prm)
        for i, prm in enumerate(lines):
            order = ("with", "without") if i % 2 == 0 else ("without", "with")
            for which in order:
                scene = prm if which == "with" else dataclasses.replace(prm, pylons=None)
                c0, t0 = time.process_time(), time.perf_counter()
                sim.render(scene)
                cpu[which].append((time.process_time() - c0) * 1000)
                wall[which].append((time.perf_counter() - t0) * 1000)
    n_segments = [len(segments(p.pylons)[0]) for p in lines]

    def ms(v: list[float]) -> dict[str, float]:
        return {"mean_ms": round(float(np.mean(v)), 2), "median_ms": round(float(np.median(v)), 2)}

    result = {
        "resolution": [width, height],
        "images": args.num_images,
        "images_with_a_line": len(lines),
        "segments_per_line": {"mean": round(float(np.mean(n_segments)), 1), "max": int(np.max(n_segments))},
        "cpu": {k: ms(v) for k, v in cpu.items()},
        "wall": {k: ms(v) for k, v in wall.items()},
        "cpu_extra_ms_per_line": round(float(np.mean(cpu["with"]) - np.mean(cpu["without"])), 2),
        "cpu_ratio": round(float(np.mean(cpu["with"]) / np.mean(cpu["without"])), 3),
        "loadavg": [round(v, 2) for v in os.getloadavg()],
        "cpu_count": os.cpu_count(),
    }
    write_results(RESULTS, result)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
