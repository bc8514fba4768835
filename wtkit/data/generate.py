"""``wtkit gen-data``: a labelled synthetic dataset of wind turbines in the YOLOv5 layout.

:func:`generate_dataset` prepares the output folder, renders the images that are still missing
(in this process or in a pool of worker processes, each owning one
:class:`~wtkit.sim.Simulator`), then assembles the shared files when every image is present
(:mod:`wtkit.data.finalize`). See docs/dataset.md for the files and their conventions.

Determinism: image ``i`` depends only on ``(seed, i)`` and the config, so any ``workers``, any
order, any ``shard`` split and any number of kills and resumes give byte-identical files.

Shards: ``shard=(I, N)`` makes only the images with ``index % N == I``. All shards of a job write
into one folder (a shared filesystem; run them with ``--resume`` so that each may find the folder
already started), and whichever shard finds every image present writes the shared files. Shards
written to separate folders merge by copying the folders into one and running ``--resume`` there,
which renders nothing and writes the shared files.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from wtkit.config import to_mapping
from wtkit.data.finalize import finalize
from wtkit.data.genconfig import GenConfig, config_yaml, first_difference, load_gen_config
from wtkit.data.layout import Layout, Mode, check_out_dir, clear_outputs, ensure_writable, stem_of
from wtkit.data.splits import SPLIT_NAMES, assign_splits
from wtkit.data.worker import init_worker, make_counted, one_opencv_thread, open_simulator, peak_rss_mb, work
from wtkit.errors import ConfigError
from wtkit.fsio import atomic_write_text
from wtkit.sim import CLASS_NAMES

logger = logging.getLogger(__name__)

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class GenSummary:
    """What one ``generate_dataset`` call did.

    Attributes:
        out: the dataset folder (absolute).
        num_images: images in the whole dataset.
        shard: ``(I, N)`` of this call (``(0, 1)`` for all images).
        generated: images rendered by this call.
        skipped: images of this shard already present (resumed).
        labels: labelled instances in the images rendered by this call.
        missing: images of the dataset still missing (other shards); 0 when complete.
        complete: whether the shared files (manifest, COCO, data.yaml, preview) were written.
        seconds: wall time of the call.
        images_per_s: rendered images per second of the rendering phase (worker start included).
        peak_worker_rss_mb: largest peak resident memory of a rendering process (MiB).
        cpu_ms_per_image: mean CPU time of a rendered image in its rendering process (ms; Simulator
            start excluded): the cost per image on an otherwise idle core.
        stats: counts and box sizes of the whole dataset (see finalize.dataset_stats); ``None``
            when not complete.
    """

    out: Path
    num_images: int
    shard: tuple[int, int]
    generated: int
    skipped: int
    labels: int
    missing: int
    complete: bool
    seconds: float
    images_per_s: float
    peak_worker_rss_mb: float
    cpu_ms_per_image: float
    stats: dict[str, Any] | None = field(default=None, repr=False)


def stored_config_path(out: str | Path) -> Path | None:
    """``DIR/config.yaml`` when ``out`` holds a (partial) dataset, else ``None``."""
    path = Path(out) / "config.yaml"
    return path if path.is_file() else None


def _check_same_config(layout: Layout, cfg: GenConfig) -> None:
    stored = load_gen_config(layout.config)
    diff = first_difference(to_mapping(stored), to_mapping(cfg))
    if diff is not None:
        key, old, new = diff
        raise ConfigError(
            f"{layout.config}: the dataset was generated with {key}={old!r}, this run asks for {new!r} "
            "(use the same options, or --overwrite)"
        )


def _is_done(layout: Layout, done: set[str], index: int, split: int, cfg: GenConfig) -> bool:
    """Image ``index`` has its record, a non-empty image file and its label file."""
    stem = stem_of(index, cfg.num_images)
    if stem not in done:
        return False
    image = layout.image(SPLIT_NAMES[split], stem)
    return image.is_file() and image.stat().st_size > 0 and layout.label(SPLIT_NAMES[split], stem).is_file()


def prepare(cfg: GenConfig, out: str | Path, mode: Mode, shard: tuple[int, int]) -> Layout:
    """Validate and prepare the output folder; nothing is changed until every check passed."""
    root = Path(os.path.abspath(Path(out).expanduser()))
    if mode == "overwrite" and shard[1] > 1:
        raise ConfigError("--overwrite: not allowed with --shard (shards share DIR; clear it once before the job)")
    layout = Layout(root, cfg.image_suffix)
    existing = check_out_dir(root, mode)
    if existing and mode == "resume" and layout.config.is_file():
        _check_same_config(layout, cfg)
    ensure_writable(root)
    if existing and mode == "overwrite":
        clear_outputs(root)
    elif existing:
        removed = layout.remove_temp_files(shard)
        if removed:
            logger.info("removed %d temporary files of an interrupted run", removed)
    atomic_write_text(layout.config, config_yaml(cfg))
    return layout


def generate_dataset(
    cfg: GenConfig,
    out: str | Path,
    *,
    workers: int = 1,
    shard: tuple[int, int] = (0, 1),
    mode: Mode = "new",
    progress: Progress | None = None,
) -> GenSummary:
    """Generate (or continue) the dataset ``cfg`` in folder ``out``.

    Args:
        cfg: the dataset's configuration.
        out: the dataset folder; must be empty or absent for ``mode="new"``.
        workers: rendering processes (1 renders in this process).
        shard: ``(I, N)``: make only images with ``index % N == I``.
        mode: ``"new"``, ``"resume"`` (continue a dataset of the same config; an empty folder
            starts one) or ``"overwrite"`` (delete what gen-data wrote in ``out`` first).
        progress: called as ``progress(done, total)`` after each image of this call.

    Raises:
        ConfigError: bad options or an output folder that cannot be used (nothing is deleted).
    """
    t_start = time.perf_counter()
    if workers < 1:
        raise ConfigError(f"--workers: expected an integer >= 1, got {workers}")
    shard_i, shard_n = shard
    if not 0 <= shard_i < shard_n:
        raise ConfigError(f"--shard: expected I/N with 0 <= I < N, got {shard_i}/{shard_n}")
    layout = prepare(cfg, out, mode, shard)
    split_of = assign_splits(cfg.seed, cfg.num_images, cfg.splits)
    done = layout.done_stems()
    mine = range(shard_i, cfg.num_images, shard_n)
    tasks = [(i, int(split_of[i])) for i in mine if not _is_done(layout, done, i, int(split_of[i]), cfg)]
    skipped = len(mine) - len(tasks)
    if skipped:
        logger.info("resuming: %d of this shard's %d images already present", skipped, len(mine))

    t_render = time.perf_counter()
    labels, peak_rss, cpu_s = _render(cfg, layout, tasks, workers, progress)
    render_s = time.perf_counter() - t_render

    done = layout.done_stems()
    missing = sum(1 for i in range(cfg.num_images) if stem_of(i, cfg.num_images) not in done)
    stats = finalize(cfg, layout, CLASS_NAMES) if missing == 0 else None
    if missing:
        logger.info("%d images of other shards are still missing; the shard that completes them finalises", missing)
    return GenSummary(
        out=layout.root,
        num_images=cfg.num_images,
        shard=shard,
        generated=len(tasks),
        skipped=skipped,
        labels=labels,
        missing=missing,
        complete=stats is not None,
        seconds=time.perf_counter() - t_start,
        images_per_s=len(tasks) / render_s if tasks and render_s > 0 else 0.0,
        peak_worker_rss_mb=peak_rss,
        cpu_ms_per_image=1000 * cpu_s / len(tasks) if tasks else 0.0,
        stats=stats,
    )


def _render(
    cfg: GenConfig, layout: Layout, tasks: list[tuple[int, int]], workers: int, progress: Progress | None
) -> tuple[int, float, float]:
    """Make the images of ``tasks``.

    Returns:
        ``(labelled instances, peak RSS MiB of a rendering process, CPU seconds spent on images)``.
    """
    total = len(tasks)
    if progress is not None:
        progress(0, total)
    if not tasks:
        return 0, 0.0, 0.0
    labels, cpu_s = 0, 0.0
    workers = min(workers, total)
    if workers == 1:
        with one_opencv_thread(), open_simulator(cfg) as sim:
            for done, (index, split) in enumerate(tasks, start=1):
                _, n_labels, cpu = make_counted(sim, cfg, layout, index, split)
                labels, cpu_s = labels + n_labels, cpu_s + cpu
                if progress is not None:
                    progress(done, total)
        return labels, peak_rss_mb(), cpu_s
    peak = 0.0
    ctx = mp.get_context("spawn")
    with ctx.Pool(workers, initializer=init_worker, initargs=(cfg, str(layout.root))) as pool:
        for done, (_, n_labels, cpu, rss) in enumerate(pool.imap_unordered(work, tasks), start=1):
            labels, cpu_s, peak = labels + n_labels, cpu_s + cpu, max(peak, rss)
            if progress is not None:
                progress(done, total)
    return labels, peak, cpu_s
