"""Cost of the camera's automatic exposure (``effects.auto_exposure_prob``) and of dry land in a render.

Writes ``benchmarks/results/exposure.json``. The scenes are those of ``data/scene-dry.yaml`` with
no offshore scene. Auto exposure: each image is rendered once without sensor effects, then
:func:`wtkit.sim.effects.auto_expose` is timed on it (target and contrast drawn from the scene's
ranges), and the mean luminance it reaches is compared with its target. Dry land: each scene is
rendered with and without its ``ground.dryness``, alternating which comes first. CPU time
(``process_time``) and wall time are recorded.

Usage: ``python benchmarks/bench_exposure.py [--num-images 60] [--resolution 640x480]``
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

RESULTS = Path(__file__).resolve().parent / "results" / "exposure.json"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-images", type=int, default=60)
    ap.add_argument("--resolution", default="640x480")
    args = ap.parse_args()
    width, height = (int(v) for v in args.resolution.lower().split("x"))

    import cv2

    from wtkit.sim import Simulator, load_scene_config, sample_scene
    from wtkit.sim.effects import auto_expose

    cfg = load_scene_config(ROOT / "data" / "scene-dry.yaml",
                            {"environment.offshore_prob": 0.0, "environment.dry_land": [1.0, 1.0]})
    bare = dataclasses.replace(cfg, effects=dataclasses.replace(cfg.effects, enabled=False))
    params = [sample_scene(np.random.default_rng([0, i]), cfg, width, height) for i in range(args.num_images)]
    rng = np.random.default_rng(1)
    expose_cpu, expose_wall, miss = [], [], []
    dry = {"with": [], "without": []}
    with Simulator(bare, width, height) as sim:
        for prm in params[:3]:  # warm the unit-shape library
            sim.render(prm)
        for i, prm in enumerate(params):
            order = ("with", "without") if i % 2 == 0 else ("without", "with")
            for which in order:
                scene = prm if which == "with" else dataclasses.replace(
                    prm, ground=dataclasses.replace(prm.ground, dryness=0.0))
                c0 = time.process_time()
                rgb = sim.render(scene).rgb
                dry[which].append((time.process_time() - c0) * 1000)
            target = float(rng.uniform(*cfg.effects.exposure_target))
            contrast = float(rng.uniform(*cfg.effects.tone_contrast))
            c0, t0 = time.process_time(), time.perf_counter()
            out = auto_expose(rgb, target, contrast)
            expose_cpu.append((time.process_time() - c0) * 1000)
            expose_wall.append((time.perf_counter() - t0) * 1000)
            miss.append(abs(float(cv2.cvtColor(out, cv2.COLOR_RGB2GRAY).mean()) / 255.0 - target))

    def ms(v: list[float]) -> dict[str, float]:
        return {"mean_ms": round(float(np.mean(v)), 3), "median_ms": round(float(np.median(v)), 3)}

    result = {
        "resolution": [width, height],
        "images": args.num_images,
        "auto_exposure": {
            "cpu": ms(expose_cpu),
            "wall": ms(expose_wall),
            "luminance_error": {"median": round(float(np.median(miss)), 4), "max": round(float(np.max(miss)), 4)},
        },
        "dry_land": {
            "cpu": {k: ms(v) for k, v in dry.items()},
            "cpu_extra_ms": round(float(np.mean(dry["with"]) - np.mean(dry["without"])), 3),
        },
        "loadavg": [round(v, 2) for v in os.getloadavg()],
        "cpu_count": os.cpu_count(),
    }
    write_results(RESULTS, result)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
