"""Leading-edge accuracy of the env's perception against the simulator's ground truth (``wtkit.rl.edge_truth``).

Writes ``benchmarks/results/edge.json``. For each perception mode (``oracle``; ``yolo`` with the
shipped detector) the scripted controller (:class:`wtkit.rl.baselines.ScriptedPolicy`, built as in
``evaluate_policies``) flies the held-out evaluation episodes (seed stream ``EVAL_SEED_BASE + --seed``,
the same episodes for both modes). Every observed frame (the reset frame and every step) whose
rotor distance ``info["distance_m"]`` is within the edge search range (``edge.max_distance_m``,
45 m) is selected: a frame with a reported edge is scored (distance to the nearest visible true
leading edge, angle to it, and what the line lies on: leading edge, tower, trailing edge, another
part of a blade, other); a frame without one is counted as missing. A mode stops at ``--frames``
scored frames (or ``--max-episodes``).

A line is on a leading edge when at least ``--min-coverage`` (0.8) of its samples lie within
``--tol-px`` (6 px at 320x240) of one blade's visible true leading edge and its angle to it is
within ``--tol-deg`` (6 degrees); see :class:`wtkit.rl.edge_score.EdgeScore` for the other kinds.
The result holds, per mode: the summary at those settings, the share on a leading edge for a grid
of other tolerances and coverages, histograms of the distance (median over the line's samples),
the largest sample distance, the coverage and the angle, the same summary for operating and
feathered rotors and by distance, and how many frames were missing (split by whether the rotor
was detected). ``perception_sha256`` identifies the perception code measured (the modules of
:data:`PERCEPTION_FILES`); ``git`` the commit and whether those, ``env.py`` or ``config.py`` differ from it.

``--save-examples DIR`` writes a few PNGs per mode (bare pybullet render, 2x): true leading
edges green, true trailing edges magenta, the reported edge red (under them); tower hits first.

Usage: ``python benchmarks/bench_edge.py [--frames 200] [--modes oracle yolo] [--weights W] [--tol-px 6]
[--tol-deg 6] [--min-coverage 0.8] [--save-examples DIR]``
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import subprocess
import time
from pathlib import Path

from _results import repo_path, write_results  # paths relative to the repository (this folder is on sys.path)

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).resolve().parent / "results" / "edge.json"
DEFAULT_WEIGHTS = ROOT / "weights" / "wtkit-yolov5s-turbine.pt"
#: share on a leading edge reported for these tolerances too
TOL_GRID_PX = (2.0, 3.0, 4.0, 6.0, 8.0, 12.0)
TOL_GRID_DEG = (3.0, 6.0, 10.0)
DIST_BINS_PX = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 15.0, 20.0, 30.0, 50.0, math.inf)
ANGLE_BINS_DEG = (0.0, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0, 15.0, 20.0, 30.0, 45.0, 90.01)
RANGE_BINS_M = (0.0, 20.0, 30.0, 45.0)
COVERAGE_GRID = (0.5, 0.7, 0.8, 0.9, 1.0)
COVERAGE_BINS = (0.0, 0.2, 0.4, 0.6, 0.8, 0.9, 1.0, 1.01)
FEATHERED_DEG = 45.0
#: The perception code measured (hashed in ``perception_sha256``).
PERCEPTION_FILES = (
    "wtkit/rl/perception.py",
    "wtkit/rl/leading_edge.py",
    "wtkit/rl/tracker.py",
    "wtkit/rl/sensing.py",
)


def _histogram(values: list[float], bins: tuple[float, ...]) -> dict[str, int]:
    """Counts of the finite values per bin [lo, hi); ``none``: values without a measure (no visible edge)."""
    out = {}
    for lo, hi in zip(bins[:-1], bins[1:], strict=True):
        name = f"{lo:g}-{hi:g}" if math.isfinite(hi) else f">={lo:g}"
        out[name] = sum(math.isfinite(v) and lo <= v < hi for v in values)
    out["none"] = sum(not math.isfinite(v) for v in values)
    return out


def _clean(x: object) -> object:
    """JSON-safe copy: non-finite floats become None, floats rounded."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, float):
        return round(x, 4) if math.isfinite(x) else None
    return x


def _summary(scores: list, missing: int, tol_px: float, tol_deg: float, min_coverage: float) -> dict:
    from dataclasses import asdict

    from wtkit.rl.edge_score import summarise_scores

    return asdict(summarise_scores(scores, missing, tol_px, tol_deg, min_coverage))


def _draw(truth, edge, path: Path, label: str, pixel_offset: float = 0.5) -> None:
    import cv2
    import numpy as np

    img = np.ascontiguousarray(truth.rgb[:, :, ::-1])
    img = cv2.resize(img, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST)
    s = 2 * 8  # 2x image, 3 fractional bits

    def pts(p):
        return np.round(p * s).astype(np.int32)

    x1, y1, x2, y2 = (v + pixel_offset for v in edge)
    a, b = pts(np.array([x1, y1])), pts(np.array([x2, y2]))
    cv2.line(img, tuple(int(v) for v in a), tuple(int(v) for v in b), (0, 0, 255), 3, cv2.LINE_AA, shift=3)
    for pieces, colour in ((truth.trailing_edges, (255, 0, 255)), (truth.leading_edges, (0, 200, 0))):
        for blade in pieces:
            for p in blade:
                cv2.polylines(img, [pts(p)], False, colour, 1, cv2.LINE_AA, shift=3)
    cv2.putText(img, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.imwrite(str(path), img)


def run_mode(
    perception: str,
    frames: int,
    weights: str | None,
    seed: int,
    max_episodes: int,
    tol_px: float,
    tol_deg: float,
    min_coverage: float,
    examples: int,
    pixel_offset: float = 0.5,
) -> tuple[dict, list]:
    import gymnasium

    import wtkit.rl  # noqa: F401  (registers the env)
    from wtkit.rl.baselines import ScriptedPolicy
    from wtkit.rl.edge_score import score_edge
    from wtkit.rl.edge_truth import env_truth
    from wtkit.rl.evaluate import EVAL_SEED_BASE

    env = gymnasium.make(
        "wtkit/TurbineInspection-v0", perception=perception, weights=weights if perception == "yolo" else None
    )
    cfg = env.unwrapped.cfg
    policy = ScriptedPolicy(cfg.width, cfg.height, cfg.fov_deg, cfg.step_m, cfg.yaw_step_deg, cfg.max_depth_m)
    max_distance = cfg.edge.max_distance_m if cfg.edge.max_distance_m > 0 else math.inf
    records: list[dict] = []
    scores: list = []
    missing = {"not_detected": 0, "detected": 0}
    kept: dict[str, list] = {"tower": [], "miss": [], "hit": []}
    steps = episodes = 0
    t_truth = 0.0
    t0 = time.perf_counter()

    def observe(info: dict, episode: int) -> None:
        nonlocal t_truth
        if info["distance_m"] > max_distance:
            return
        if info["edge"] is None:
            missing["detected" if info["detected"] else "not_detected"] += 1
            return
        t = time.perf_counter()
        truth = env_truth(env)
        score = score_edge(info["edge"], truth, tol_px, tol_deg, min_coverage, pixel_offset=pixel_offset)
        t_truth += time.perf_counter() - t
        scores.append(score)
        records.append(
            {
                "episode": episode,
                "step": int(info["step"]),
                "distance_m": float(info["distance_m"]),
                "pitch_deg": truth.pitch_deg,
                "kind": score.kind,
                "visible_blades": len(truth.visible_blades()),
            }
        )
        group = "tower" if score.on_tower else ("hit" if score.within_tolerance else "miss")
        if len(kept[group]) < examples:
            kept[group].append((truth, info["edge"], f"{perception} ep{episode} step{info['step']} {score.kind}"))

    try:
        obs, info = env.reset(seed=EVAL_SEED_BASE + seed)
        while len(scores) < frames and episodes < max_episodes:
            if episodes > 0:
                obs, info = env.reset()
            observe(info, episodes)
            while len(scores) < frames:
                obs, _, terminated, truncated, info = env.step(policy(obs))
                steps += 1
                observe(info, episodes)
                if terminated or truncated:
                    break
            episodes += 1
    finally:
        env.close()
    wall = time.perf_counter() - t0
    def summary(sel: list, miss: int = 0, px: float = tol_px, deg: float = tol_deg, cov: float = min_coverage) -> dict:
        return _summary(sel, miss, px, deg, cov)

    pairs = list(zip(scores, records, strict=True))
    by_range = {}
    for lo, hi in zip(RANGE_BINS_M[:-1], RANGE_BINS_M[1:], strict=True):
        by_range[f"{lo:g}-{hi:g}m"] = summary([s for s, r in pairs if lo <= r["distance_m"] < hi])
    n_missing = missing["detected"] + missing["not_detected"]
    on_le = summary([s for s in scores if s.within_tolerance])
    out = {
        "perception": perception,
        "weights": repo_path(weights) if perception == "yolo" else None,
        "episodes": episodes,
        "steps": steps,
        "frames_scored": len(scores),
        "frames_missing": n_missing,
        "missing_split": missing,
        "summary": summary(scores, n_missing),
        "share_within_tolerance_grid": {
            f"{p:g}px_{d:g}deg": summary(scores, px=p, deg=d)["share_within_tolerance"]
            for p in TOL_GRID_PX
            for d in TOL_GRID_DEG
        },
        "share_within_tolerance_by_min_coverage": {
            f"{c:g}": summary(scores, cov=c)["share_within_tolerance"] for c in COVERAGE_GRID
        },
        "distance_px_histogram": _histogram([s.distance_px for s in scores], DIST_BINS_PX),
        "max_distance_px_histogram": _histogram([s.max_distance_px for s in scores], DIST_BINS_PX),
        "angle_deg_histogram": _histogram([s.angle_deg for s in scores], ANGLE_BINS_DEG),
        "coverage_histogram": _histogram([s.coverage for s in scores], COVERAGE_BINS),
        "lines_on_leading_edge": {k: on_le[k] for k in ("distance_quantiles_px", "angle_quantiles_deg")},
        "operating_rotor": summary([s for s, r in pairs if r["pitch_deg"] < FEATHERED_DEG]),
        "feathered_rotor": summary([s for s, r in pairs if r["pitch_deg"] >= FEATHERED_DEG]),
        "by_distance": by_range,
        "line_length_px_quantiles": dict(
            zip(("p10", "p50", "p90"), _quantile_list([s.length_px for s in scores]), strict=True)
        ),
        "wall_s": round(wall, 2),
        "truth_ms_per_frame": round(1000 * t_truth / max(len(scores), 1), 2),
    }
    ordered = kept["tower"] + kept["miss"] + kept["hit"]
    return out, ordered[:examples]


def _quantile_list(values: list[float]) -> list[float]:
    import numpy as np

    v = np.asarray([x for x in values if math.isfinite(x)], dtype=np.float64)
    return [float(np.quantile(v, q)) if v.size else math.nan for q in (0.1, 0.5, 0.9)]


def _perception_sha() -> str:
    h = hashlib.sha256()
    for name in PERCEPTION_FILES:
        h.update((ROOT / name).read_bytes())
    return h.hexdigest()[:16]


def _git_state() -> dict:
    """The commit measured and whether the perception/env differ from it (None outside a git checkout)."""
    def git(*cmd: str) -> subprocess.CompletedProcess:
        return subprocess.run(["git", *cmd], cwd=ROOT, capture_output=True, text=True, check=False)

    try:
        head = git("rev-parse", "--short", "HEAD")
        if head.returncode != 0:
            return {"commit": None, "perception_modified": None}
        diff = git("diff", "--quiet", "HEAD", "--", *PERCEPTION_FILES, "wtkit/rl/env.py", "wtkit/rl/config.py")
        return {"commit": head.stdout.strip(), "perception_modified": diff.returncode != 0}
    except OSError:
        return {"commit": None, "perception_modified": None}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200, help="scored frames per mode")
    ap.add_argument("--modes", nargs="+", choices=("oracle", "yolo"), default=["oracle", "yolo"])
    ap.add_argument("--weights", default=str(DEFAULT_WEIGHTS), help="detector checkpoint for yolo")
    ap.add_argument("--seed", type=int, default=0, help="evaluation stream offset (EVAL_SEED_BASE + seed)")
    ap.add_argument("--max-episodes", type=int, default=500, help="per mode, in case edges are rare")
    ap.add_argument("--tol-px", type=float, default=6.0, help="distance tolerance at 320x240 (px)")
    ap.add_argument("--tol-deg", type=float, default=6.0, help="angle tolerance (degrees)")
    ap.add_argument("--min-coverage", type=float, default=0.8, help="share of the line within --tol-px")
    ap.add_argument(
        "--pixel-offset",
        type=float,
        default=0.5,
        help="added to the reported edge: 0.5 for pixel-index lines (Hough), 0 for pixel-edge coordinates",
    )
    ap.add_argument("--save-examples", default=None, metavar="DIR", help="write example PNGs there")
    ap.add_argument("--examples", type=int, default=6, help="example PNGs per mode")
    ap.add_argument("--out", default=str(RESULTS), help="result JSON")
    ap.add_argument("--note", default=None, help="free text stored in the result (e.g. what code was measured)")
    args = ap.parse_args()
    if "yolo" in args.modes and not Path(args.weights).is_file():
        ap.error(f"--weights: {args.weights} is not a file (yolo needs a detector checkpoint)")
    result: dict = {
        "benchmark": "leading-edge line of the env's perception against the simulator's true leading edges",
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(), "platform": platform.platform()},
        "loadavg_before": os.getloadavg(),
        "perception_sha256": _perception_sha(),
        "git": _git_state(),
        "note": args.note,
        "settings": {
            "frames": args.frames,
            "seed": args.seed,
            "tol_px": args.tol_px,
            "tol_deg": args.tol_deg,
            "min_coverage": args.min_coverage,
            "pixel_offset": args.pixel_offset,
            "policy": "scripted",
            "selection": "observed frames with info['distance_m'] <= edge.max_distance_m",
            "kinds": "leading_edge | tower | trailing_edge | blade | other (wtkit.rl.edge_score.EdgeScore)",
        },
    }
    example_dir = Path(args.save_examples) if args.save_examples else None
    if example_dir is not None:
        example_dir.mkdir(parents=True, exist_ok=True)
    for mode in args.modes:
        out, examples = run_mode(
            mode,
            args.frames,
            args.weights,
            args.seed,
            args.max_episodes,
            args.tol_px,
            args.tol_deg,
            args.min_coverage,
            args.examples if example_dir is not None else 0,
            args.pixel_offset,
        )
        result[mode] = out
        if example_dir is not None:
            for i, (truth, edge, label) in enumerate(examples):
                _draw(truth, edge, example_dir / f"{mode}_{i:02d}_{label.split()[-1]}.png", label, args.pixel_offset)
    result["loadavg_after"] = os.getloadavg()
    result = _clean(result)
    write_results(args.out, result)
    print(json.dumps({m: result[m]["summary"] for m in args.modes}, indent=2))


if __name__ == "__main__":
    main()
