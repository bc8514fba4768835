"""Time to read the image sizes of a 5,000-image dataset with ``wtkit.data.yolo.image_size``.

Writes ``benchmarks/results/image_sizes.json``. A temporary folder receives 5,000 small JPEGs
(32-160 x 24-120 pixels, Pillow quality 75; every tenth with an EXIF block, half of those with
orientation 6, so both the plain and the EXIF path are read) and 500 small PNGs. What is timed is
``image_size`` over all of them, in sorted order, in a fresh process each time (so the size cache is
empty), after one warm-up call on a JPEG and a PNG outside the set (so imports are not timed). Wall
and CPU time (``process_time``) are recorded; the CPU time is the one to judge by on a shared
machine.

``--baseline-root PATH`` also times another checkout of wtkit, for example the commit before a
change to the size reader (``git worktree add ../wt-base <commit>``): its ``wtkit.data.yolo`` is
imported in a subprocess whose ``PYTHONPATH`` is that folder, the current tree's the same way with
this repository. Runs alternate between the two (the first of each round swaps) so a change in the
machine's load falls on both. Both must give the same sizes (a digest of all of them is compared).
The result records each one's median and per-run seconds and the ratio current / baseline.

Usage: ``python benchmarks/bench_image_sizes.py [--jpegs 5000] [--pngs 500] [--repeats 7]
[--baseline-root PATH]``
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _results import ROOT, write_results  # paths relative to the repository (this folder is on sys.path)

RESULTS = Path(__file__).resolve().parent / "results" / "image_sizes.json"


def make_images(folder: Path, n_jpegs: int, n_pngs: int, seed: int = 0) -> None:
    """The dataset's images in ``folder/images``, and one JPEG and one PNG for the warm-up in ``folder``."""
    import numpy as np
    from PIL import Image

    (folder / "images").mkdir(parents=True)
    rng = np.random.default_rng(seed)
    for i in range(n_jpegs + n_pngs + 2):
        w, h = int(rng.integers(32, 161)), int(rng.integers(24, 121))
        im = Image.fromarray(rng.integers(0, 256, (h, w, 3), dtype=np.uint8))
        if i >= n_jpegs + n_pngs:  # the warm-up files
            im.save(folder / ("warm.jpg" if i % 2 else "warm.png"))
        elif i >= n_jpegs:
            im.save(folder / "images" / f"{i:05d}.png")
        else:
            exif = Image.Exif()
            if i % 10 == 0:
                exif[0x010F] = "wtkit"  # camera maker
                exif[0x0112] = 6 if i % 20 == 0 else 1
            im.save(folder / "images" / f"{i:05d}.jpg", quality=75, exif=exif.tobytes() if i % 10 == 0 else b"")


def worker(folder: Path) -> dict:
    """One timed pass (run in a subprocess): ``image_size`` of every image in ``folder/images``."""
    import wtkit
    from wtkit.data.yolo import image_size

    image_size(folder / "warm.jpg")
    image_size(folder / "warm.png")
    paths = sorted((folder / "images").iterdir())
    t0, c0 = time.perf_counter(), time.process_time()
    sizes = [image_size(p) for p in paths]
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    digest = hashlib.sha256(json.dumps(sizes).encode()).hexdigest()[:16]
    return {"wall_s": wall, "cpu_s": cpu, "images": len(paths), "sizes_sha256": digest, "wtkit": wtkit.__file__}


def run_pass(root: Path, folder: Path) -> dict:
    """:func:`worker` in a fresh Python process importing wtkit from ``root``."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    cmd = [sys.executable, __file__, "--worker", str(folder)]
    out = json.loads(subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout)
    if Path(out["wtkit"]).resolve().parent.parent != root.resolve():
        raise SystemExit(f"the pass imported wtkit from {out['wtkit']}, not from {root}")
    return out


def _commit(root: Path) -> str | None:
    """``git describe --always --dirty`` of ``root`` (None outside a git checkout)."""
    try:
        res = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=root, capture_output=True, text=True)
    except OSError:
        return None
    return res.stdout.strip() if res.returncode == 0 else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jpegs", type=int, default=5000)
    ap.add_argument("--pngs", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=7, help="timed passes of each tree")
    ap.add_argument("--baseline-root", type=Path, default=None, help="another wtkit checkout to time as well")
    ap.add_argument("--worker", type=Path, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker is not None:
        print(json.dumps(worker(args.worker)))
        return
    if args.baseline_root is not None and not (args.baseline_root / "wtkit" / "data" / "yolo.py").is_file():
        raise SystemExit(f"--baseline-root {args.baseline_root}: no wtkit/data/yolo.py there")

    trees = {"current": ROOT}
    if args.baseline_root is not None:
        trees["baseline"] = args.baseline_root.resolve()
    load_before = os.getloadavg()
    runs: dict[str, list[dict]] = {name: [] for name in trees}
    with tempfile.TemporaryDirectory(prefix="wtkit-bench-sizes-") as tmp:
        folder = Path(tmp)
        t0 = time.perf_counter()
        make_images(folder, args.jpegs, args.pngs)
        make_s = time.perf_counter() - t0
        for r in range(args.repeats):
            order = list(trees) if r % 2 == 0 else list(reversed(trees))
            for name in order:
                runs[name].append(run_pass(trees[name], folder))
    digests = {name: {run["sizes_sha256"] for run in rs} for name, rs in runs.items()}
    result: dict = {
        "benchmark": "image_size of every image of a dataset (fresh process, empty cache, imports not timed)",
        "data": {"jpegs": args.jpegs, "pngs": args.pngs, "exif_every": 10, "generate_s": round(make_s, 2)},
        "repeats": args.repeats,
        "same_sizes": len(set().union(*digests.values())) == 1,
        "sizes_sha256": sorted(set().union(*digests.values())),
    }
    for name, rs in runs.items():
        n = rs[0]["images"]
        result[name] = {
            "root": str(trees[name]),
            "commit": _commit(trees[name]),
            "median_cpu_s": round(statistics.median(run["cpu_s"] for run in rs), 4),
            "median_wall_s": round(statistics.median(run["wall_s"] for run in rs), 4),
            "median_cpu_us_per_image": round(statistics.median(run["cpu_s"] for run in rs) / n * 1e6, 1),
            "runs_cpu_s": [round(run["cpu_s"], 4) for run in rs],
            "runs_wall_s": [round(run["wall_s"], 4) for run in rs],
        }
    if "baseline" in runs:
        result["ratio_current_over_baseline"] = {
            "cpu": round(result["current"]["median_cpu_s"] / result["baseline"]["median_cpu_s"], 3),
            "wall": round(result["current"]["median_wall_s"] / result["baseline"]["median_wall_s"], 3),
        }
    from PIL import __version__ as pillow_version

    result.update(
        loadavg_before=[round(v, 2) for v in load_before],
        loadavg_after=[round(v, 2) for v in os.getloadavg()],
        cpu_count=os.cpu_count(),
        python=platform.python_version(),
        pillow=pillow_version,
    )
    write_results(RESULTS, result)
    print(json.dumps(result, indent=2))
    if not result["same_sizes"]:
        raise SystemExit("the trees disagree on the image sizes (see sizes_sha256)")


if __name__ == "__main__":
    main()
