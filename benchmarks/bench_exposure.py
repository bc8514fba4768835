"""Cost of the camera's automatic exposure (``effects.auto_exposure_prob``) and of dry land in a render.

Writes ``benchmarks/results/exposure.json``. The scenes are those of ``data/scene-dry.yaml`` with
no offshore scene, rendered without sensor effects. Dry land: each scene is rendered with and
without its ``ground.dryness``, alternating which comes first (``_render_cost.paired_render_ms``).
Auto exposure: :func:`wtkit.sim.effects.auto_expose` is timed on each dry scene's render (target
and contrast drawn from the scene's ranges), and the mean luminance it reaches is compared with its
target. CPU time (``process_time``) and wall time are recorded.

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
from _render_cost import ms_summary, paired_render_ms  # this folder is on sys.path
from _results import ROOT, write_results  # paths relative to the repository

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
    with Simulator(bare, width, height) as sim:
        times, images = paired_render_ms(
            sim, params, lambda prm: dataclasses.replace(prm, ground=dataclasses.replace(prm.ground, dryness=0.0)))
    dry = times["cpu"]
    rng = np.random.default_rng(1)
    expose_cpu, expose_wall, miss = [], [], []
    for rgb in images:  # the dry scenes' renders, without sensor effects
        target = float(rng.uniform(*cfg.effects.exposure_target))
        contrast = float(rng.uniform(*cfg.effects.tone_contrast))
        c0, t0 = time.process_time(), time.perf_counter()
        out = auto_expose(rgb, target, contrast)
        expose_cpu.append((time.process_time() - c0) * 1000)
        expose_wall.append((time.perf_counter() - t0) * 1000)
        miss.append(abs(float(cv2.cvtColor(out, cv2.COLOR_RGB2GRAY).mean()) / 255.0 - target))

    result = {
        "resolution": [width, height],
        "images": args.num_images,
        "auto_exposure": {
            "cpu": ms_summary(expose_cpu, 3),
            "wall": ms_summary(expose_wall, 3),
            "luminance_error": {"median": round(float(np.median(miss)), 4), "max": round(float(np.max(miss)), 4)},
        },
        "dry_land": {
            "cpu": {k: ms_summary(v, 3) for k, v in dry.items()},
            "cpu_extra_ms": round(float(np.mean(dry["with"]) - np.mean(dry["without"])), 3),
        },
        "loadavg": [round(v, 2) for v in os.getloadavg()],
        "cpu_count": os.cpu_count(),
    }
    write_results(RESULTS, result)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
