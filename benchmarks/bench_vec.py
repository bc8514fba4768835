"""Perception batched over environments: yolo env steps/s of the vector envs against one env at a time.

Writes ``benchmarks/results/vec.json``. The machine's speed varies from day to day, so every design is
timed in the same run, in alternating rounds (``--rounds``), with the same seeded random actions, and
the ratios to the unbatched path are what holds:

- ``unbatched``: one environment, the detector on one frame per step with one torch thread (the
  training path before batching: ``--n-envs 1``);
- ``grouped_<n>``: :class:`wtkit.rl.vec.GroupedVecEnv`, ``n`` environments in one worker process per
  core, each worker running its environments' detector once per vector step (the training default
  for yolo perception is 8);
- ``processes_2``: 2 environments in 2 workers, no batching (one env per process);
- ``batched_threads_4``: :class:`wtkit.rl.vec.BatchedPerceptionVecEnv`, 4 environments in this
  process, one forward pass with 2 torch threads per vector step.

``--train-steps N`` (0 skips) also times two short ``train-policy`` runs (validation every
``N // 2`` steps, 20 episodes, as the default run) with ``--n-envs 1`` and with the default 8.
``os.getloadavg()`` is recorded: numbers taken while other jobs run are not comparable.

Usage: ``python benchmarks/bench_vec.py [--steps 240] [--rounds 2] [--train-steps 2000]``
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

from _results import repo_path, write_results  # paths relative to the repository (this folder is on sys.path)

RESULTS = Path(__file__).resolve().parent / "results" / "vec.json"
WEIGHTS = Path(__file__).resolve().parents[1] / "weights" / "wtkit-yolov5s-turbine.pt"


def _venv(design: str, weights: str) -> tuple[object, int]:
    from stable_baselines3.common.vec_env import DummyVecEnv

    from wtkit.rl.config import EnvConfig
    from wtkit.rl.sensing import make_detector
    from wtkit.rl.vec import BatchedPerceptionVecEnv, GroupedVecEnv, inspection_env

    cfg = EnvConfig()
    fn = functools.partial(inspection_env, perception="yolo", weights=weights, config=cfg)
    make = functools.partial(make_detector, weights, cfg)
    if design == "unbatched":
        return DummyVecEnv([lambda: fn(None)]), 1
    if design.startswith("grouped_"):
        n = int(design.split("_")[1])
        return GroupedVecEnv([fn] * n, 2, make, threads=1), n
    if design == "processes_2":
        return GroupedVecEnv([fn] * 2, 2, make, threads=1), 2
    if design == "batched_threads_4":
        det = make()
        return BatchedPerceptionVecEnv([lambda: fn(det)] * 4, det, threads=2), 4
    raise ValueError(design)


def time_design(design: str, steps: int, weights: str, seed: int) -> dict:
    """Env steps/s of one design over at least ``steps`` environment steps (after a warm-up step)."""
    import numpy as np

    venv, n = _venv(design, weights)
    rng = np.random.default_rng(seed)
    venv.seed(seed)
    venv.reset()
    venv.step(rng.integers(0, 7, size=n))
    done, t0 = 0, time.perf_counter()
    while done < steps:
        venv.step(rng.integers(0, 7, size=n))
        done += n
    wall = time.perf_counter() - t0
    venv.close()
    return {"steps": done, "wall_s": round(wall, 3), "steps_per_s": round(done / wall, 2)}


def time_training(n_envs: int, steps: int, weights: str) -> dict:
    from wtkit.rl.train import TrainConfig, train_policy

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = train_policy(
            TrainConfig(
                steps=steps, n_envs=n_envs, weights=weights, project=tmp, name="bench", eval_every=steps // 2,
                checkpoint_every=steps, plots=False,
            )
        )
        total = time.perf_counter() - t0
    return {"n_envs": n_envs, "steps": steps, "learn_wall_s": round(res.wall_s, 1), "total_wall_s": round(total, 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=240, help="environment steps per design and round")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--designs", nargs="+", default=["unbatched", "grouped_8", "grouped_4", "processes_2",
                                                      "batched_threads_4"])
    ap.add_argument("--train-steps", type=int, default=2000)
    ap.add_argument("--weights", default=str(WEIGHTS))
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    result: dict = {
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(), "platform": platform.platform()},
        "loadavg_before": os.getloadavg(),
        "weights": repo_path(args.weights),
        "rounds": {},
    }
    for r in range(args.rounds):
        for design in args.designs:
            result["rounds"].setdefault(design, []).append(time_design(design, args.steps, args.weights, seed=r))
    base = statistics.median(x["steps_per_s"] for x in result["rounds"]["unbatched"])
    result["median_steps_per_s"] = {
        d: statistics.median(x["steps_per_s"] for x in rows) for d, rows in result["rounds"].items()
    }
    result["ratio_to_unbatched"] = {d: round(v / base, 2) for d, v in result["median_steps_per_s"].items()}
    if args.train_steps > 0:
        runs = [time_training(1, args.train_steps, args.weights), time_training(0, args.train_steps, args.weights)]
        result["train_policy"] = runs
        result["train_time_ratio"] = round(runs[1]["learn_wall_s"] / runs[0]["learn_wall_s"], 3)
    result["loadavg_after"] = os.getloadavg()
    result["targets"] = {"ratio_to_unbatched": 2.0, "train_time_ratio": 0.4}
    write_results(RESULTS, result)
    import json

    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
