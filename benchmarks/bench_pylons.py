"""Cost of power lines in a rendered image: ``Simulator.render`` with and without the line.

Writes ``benchmarks/results/pylons.json``. The scenes are those of ``data/scene-pylons.yaml`` with
``pylons.prob`` 1 and no offshore scene, so every image has a line (a scene keeps its line when no
pylon could stand clear of the turbines: those are counted). Each scene is rendered twice, with its
line and with ``pylons=None``, alternating which comes first (``_render_cost.paired_render_ms``);
the CPU time per image (``process_time``, the figure that does not depend on the machine's load)
and the wall time are recorded, with the segments drawn per image.

Usage: ``python benchmarks/bench_pylons.py [--num-images 100] [--resolution 640x480]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from pathlib import Path

import numpy as np
from _render_cost import ms_summary, paired_render_ms  # this folder is on sys.path
from _results import ROOT, write_results  # paths relative to the repository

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
    with Simulator(cfg, width, height) as sim:
        times, _ = paired_render_ms(sim, lines, lambda prm: dataclasses.replace(prm, pylons=None))
    cpu, wall = times["cpu"], times["wall"]
    n_segments = [len(segments(p.pylons)[0]) for p in lines]

    result = {
        "resolution": [width, height],
        "images": args.num_images,
        "images_with_a_line": len(lines),
        "segments_per_line": {"mean": round(float(np.mean(n_segments)), 1), "max": int(np.max(n_segments))},
        "cpu": {k: ms_summary(v) for k, v in cpu.items()},
        "wall": {k: ms_summary(v) for k, v in wall.items()},
        "cpu_extra_ms_per_line": round(float(np.mean(cpu["with"]) - np.mean(cpu["without"])), 2),
        "cpu_ratio": round(float(np.mean(cpu["with"]) / np.mean(cpu["without"])), 3),
        "loadavg": [round(v, 2) for v in os.getloadavg()],
        "cpu_count": os.cpu_count(),
    }
    write_results(RESULTS, result)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
