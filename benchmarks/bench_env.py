"""Speed of ``wtkit/TurbineInspection-v0``: env steps/s with oracle and yolo perception, and where the time goes.

Writes ``benchmarks/results/env.json``. Each perception runs in a fresh process with ``--threads``
torch threads (default 1, the fastest on a shared 2-core machine), random actions from a seeded generator,
``--steps`` steps after one warm-up episode. Time shares: physics (the drone's controller and
pybullet stepping), rendering (the bare pybullet render for oracle; render + sky, haze and
sensor effects for yolo), detector (YOLOv5 forward + NMS) and edge detection (blur, Canny,
Hough); the rest is observation encoding, reward, resets (scene builds) and Python overhead.
Targets on 2 cores: >= 100 steps/s oracle, >= 15 steps/s yolo (yolov5s at 320). The yolo phase
runs the detector with 1 thread (the default); ``yolo_2_threads`` with ``detector_threads=2``;
``yolo_compiled`` with ``detector_compile=True`` (``torch.compile``; the compilation falls in the
first reset, reported as ``first_reset_s``, not in the timed steps).

``--train-run DIR`` adds the wall time of a finished ``wtkit train-policy`` run (its summary.json).
``os.getloadavg()`` is recorded beside the numbers: the machine may be shared.

Usage: ``python benchmarks/bench_env.py [--steps 600] [--yolo-steps 150] [--weights W] [--train-run DIR]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from _results import repo_path, write_results  # paths relative to the repository (this folder is on sys.path)

RESULTS = Path(__file__).resolve().parent / "results" / "env.json"
#: phase name -> (perception, detector_compile, detector_threads)
PHASES = {
    "oracle": ("oracle", False, 1),
    "yolo": ("yolo", False, 1),
    "yolo_2_threads": ("yolo", False, 2),
    "yolo_compiled": ("yolo", True, 1),
}
ROOT = Path(__file__).resolve().parents[1]
WEIGHT_CANDIDATES = (
    ROOT / "weights" / "wtkit-yolov5s-turbine.pt",
    ROOT / "runs" / "detect" / "base" / "weights" / "best.pt",
)


def _timed(owner: object, name: str, bucket: dict[str, float], key: str) -> None:
    fn = getattr(owner, name)

    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            bucket[key] += time.perf_counter() - t

    setattr(owner, name, wrapper)


def phase(
    perception: str, steps: int, threads: int, weights: str | None, compile: bool = False, detector_threads: int = 1
) -> dict:
    import gymnasium
    import numpy as np
    import torch

    torch.set_num_threads(threads)
    import wtkit.rl  # noqa: F401
    import wtkit.rl.perception as perc
    from wtkit.sim import Simulator
    from wtkit.sim.drone import Drone

    note = None
    if perception == "yolo" and weights is None:
        import tempfile

        from wtkit.detect import YOLOv5, save_checkpoint

        weights = str(Path(tempfile.gettempdir()) / "bench_env_yolov5s_random.pt")
        save_checkpoint(
            weights, YOLOv5("s", nc=3, names=["rotor", "blade", "tower"]), names=["rotor", "blade", "tower"], imgsz=320
        )
        note = (
            "no trained detector found: randomly initialised yolov5s "
            "(same compute; no detections, so episodes end early)"
        )
    t = {"physics": 0.0, "render": 0.0, "detector": 0.0, "edge": 0.0}
    _timed(Drone, "fly", t, "physics")
    _timed(Simulator, "camera_image" if perception == "oracle" else "render_view", t, "render")
    _timed(perc, "detect_leading_edge", t, "edge")
    env = gymnasium.make("wtkit/TurbineInspection-v0", perception=perception, weights=weights,
                         config={"detector_compile": compile, "detector_threads": detector_threads})
    if perception == "yolo":
        _timed(env.unwrapped, "_detect", t, "detector")
    rng = np.random.default_rng(0)
    t_first = time.perf_counter()
    env.reset(seed=0)
    first_reset_s = time.perf_counter() - t_first  # includes the compilation with compile=True
    while True:  # warm-up episode
        _, _, term, trunc, _ = env.step(int(rng.integers(7)))
        if term or trunc:
            break
    for k in t:
        t[k] = 0.0
    env.reset()
    resets = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(int(rng.integers(7)))
        if term or trunc:
            env.reset()
            resets += 1
    wall = time.perf_counter() - t0
    env.close()
    out = {
        "steps": steps,
        "resets": resets,
        "wall_s": round(wall, 3),
        "steps_per_s": round(steps / wall, 2),
        "ms_per_step": round(1000 * wall / steps, 3),
        "share": {k: round(v / wall, 3) for k, v in t.items()} | {"other": round(1 - sum(t.values()) / wall, 3)},
        "ms_per_step_by_part": {k: round(1000 * v / steps, 3) for k, v in t.items()},
        "threads": threads,
        "weights": repo_path(weights),
        "detector_compile": compile,
        "detector_threads": detector_threads,
        "first_reset_s": round(first_reset_s, 2),
    }
    if note:
        out["note"] = note
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=600, help="oracle steps")
    ap.add_argument("--yolo-steps", type=int, default=150, help="yolo steps")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (1: see EnvConfig.detector_threads)")
    ap.add_argument(
        "--weights", default=None, help="detector checkpoint for yolo (default: shipped/interim if present)"
    )
    ap.add_argument("--train-run", default=None, help="a finished train-policy run folder (reads summary.json)")
    ap.add_argument("--phase", choices=PHASES, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.phase:
        perception, compile, detector_threads = PHASES[args.phase]
        result = phase(perception, args.steps, args.threads, args.weights, compile, detector_threads)
        print(json.dumps(result))
        return
    weights = args.weights or next((str(p) for p in WEIGHT_CANDIDATES if p.is_file()), None)
    result: dict = {
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(), "platform": platform.platform()},
        "loadavg_before": os.getloadavg(),
    }
    for name, (perception, _, _) in PHASES.items():
        cmd = [
            sys.executable,
            __file__,
            "--phase",
            name,
            "--steps",
            str(args.steps if perception == "oracle" else args.yolo_steps),
            "--threads",
            str(args.threads),
        ]
        if perception != "oracle" and weights:
            cmd += ["--weights", weights]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=True)
        result[name] = json.loads(proc.stdout.strip().splitlines()[-1])
    if args.train_run:
        summary = json.loads((Path(args.train_run) / "summary.json").read_text())
        result["train_policy_run"] = {"run": repo_path(args.train_run)} | summary
    result["loadavg_after"] = os.getloadavg()
    result["targets"] = {"oracle_steps_per_s": 100, "yolo_steps_per_s": 15}
    write_results(RESULTS, result)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
