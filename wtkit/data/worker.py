"""One image of a dataset: sample its scene, render it, label it from the mask, write its files.

All randomness of image ``index`` comes from ``numpy.random.default_rng([seed, index])``, so an
image's bytes do not depend on which worker renders it or in which order. Files are written
atomically in the order image → label → depth/mask → record; the record marks the image done.
"""

from __future__ import annotations

import contextlib
import os
import resource
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from wtkit.data.genconfig import GenConfig
from wtkit.data.labels import keep_box, part_stats, truncation, visibility, visible_box, yolo_line
from wtkit.data.layout import Layout, stem_of
from wtkit.data.splits import SPLIT_NAMES
from wtkit.fsio import atomic_write_bytes, atomic_write_json, atomic_write_text
from wtkit.sim import CLASS_NAMES, Frame, Simulator, sample_scene

DEPTH_UNIT_M = 0.01
"""Depth PNG unit: one count = 1 cm; 0 = no surface (sky or beyond 655.34 m)."""


def encode_image(rgb: np.ndarray, image_format: str, jpeg_quality: int) -> bytes:
    """Encode an RGB uint8 (H, W, 3) image as JPEG (given quality, 4:2:0) or PNG (OpenCV defaults)."""
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    params = [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality] if image_format == "jpg" else []
    ok, buf = cv2.imencode(f".{image_format}", bgr, params)
    if not ok:
        raise RuntimeError(f"{image_format} encoding failed")
    return buf.tobytes()


def encode_depth(depth: np.ndarray) -> bytes:
    """Planar depth in metres (H, W) float → uint16 PNG in centimetres (0 = no surface)."""
    cm = np.where(np.isfinite(depth), np.round(depth / DEPTH_UNIT_M), 0.0)
    cm = np.where(cm > 65535, 0, cm).astype(np.uint16)
    ok, buf = cv2.imencode(".png", cm)
    if not ok:
        raise RuntimeError("depth PNG encoding failed")
    return buf.tobytes()


def encode_mask(seg: np.ndarray) -> bytes:
    """Part-id mask (H, W) int (-1 = nothing) → uint16 PNG of ``id + 1`` (0 = nothing)."""
    ok, buf = cv2.imencode(".png", (seg.astype(np.int64) + 1).clip(0, 65535).astype(np.uint16))
    if not ok:
        raise RuntimeError("mask PNG encoding failed")
    return buf.tobytes()


def label_frame(frame: Frame, cfg: GenConfig) -> list[dict[str, Any]]:
    """Instances of a rendered frame with visible box, fractions and whether each becomes a label.

    Returns:
        One dict per scene object, in the simulator's order: ``class``, ``class_id``, ``turbine``,
        ``blade``, ``box`` (visible ``[x1, y1, x2, y2]`` px, half-open, or ``None``), ``visible_px``,
        ``amodal_box``, ``amodal_px``, ``amodal_px_in_frame``, ``visibility``, ``truncation``,
        ``labelled`` and ``part_ids``.
    """
    stats = part_stats(frame.seg)
    out = []
    for obj in frame.objects:
        box, pixels = visible_box(stats, obj.part_ids)
        vis = visibility(pixels, obj.amodal_px)
        out.append(
            {
                "class": obj.category,
                "class_id": CLASS_NAMES.index(obj.category),
                "turbine": obj.turbine,
                "blade": obj.blade,
                "box": list(box) if box is not None else None,
                "visible_px": pixels,
                "amodal_box": [round(float(v), 3) for v in obj.amodal_box],
                "amodal_px": int(obj.amodal_px),
                "amodal_px_in_frame": int(obj.amodal_px_in_frame),
                "visibility": round(vis, 6),
                "truncation": round(truncation(obj.amodal_px_in_frame, obj.amodal_px), 6),
                "labelled": keep_box(box, pixels, vis, cfg.min_pixels, cfg.min_box_side, cfg.min_visibility),
                "part_ids": [int(p) for p in obj.part_ids],
            }
        )
    return out


def camera_record(frame: Frame) -> dict[str, Any]:
    """Camera pose and intrinsics as JSON-able data (world frame, metres; K in pixels)."""
    cam = frame.camera
    return {
        "position": [float(v) for v in cam.position],
        "target": [float(v) for v in cam.target],
        "up": [float(v) for v in cam.up],
        "fov_deg": float(cam.fov_deg),
        "width": int(cam.width),
        "height": int(cam.height),
        "near": float(cam.near),
        "far": float(cam.far),
        "K": np.asarray(cam.intrinsics(), float).round(6).tolist(),
        "view_matrix": np.asarray(cam.view_matrix(), float).round(9).tolist(),
    }


def make_image(sim: Simulator, cfg: GenConfig, layout: Layout, index: int, split: int) -> dict[str, Any]:
    """Render, label and write image ``index`` into ``split``; return its record (also written)."""
    split_name = SPLIT_NAMES[split]
    stem = stem_of(index, cfg.num_images)
    rng = np.random.default_rng([cfg.seed, index])
    params = sample_scene(rng, cfg.scene, cfg.width, cfg.height)
    frame = sim.render(params)
    instances = label_frame(frame, cfg)
    image_path = layout.image(split_name, stem)
    # no fsync per file: renames keep every file whole when the process is killed (the data is in the
    # page cache); after a machine crash, generate_dataset re-renders images whose files are empty
    atomic_write_bytes(image_path, encode_image(frame.rgb, cfg.image_format, cfg.jpeg_quality), fsync=False)
    lines = [yolo_line(i["class_id"], i["box"], cfg.width, cfg.height) for i in instances if i["labelled"]]
    atomic_write_text(layout.label(split_name, stem), "".join(f"{line}\n" for line in lines), fsync=False)
    if cfg.save_depth:
        atomic_write_bytes(layout.depth(split_name, stem), encode_depth(frame.depth), fsync=False)
    if cfg.save_masks:
        atomic_write_bytes(layout.mask(split_name, stem), encode_mask(frame.seg), fsync=False)
    record = {
        "index": index,
        "stem": stem,
        "split": split_name,
        "seed": cfg.seed,
        "file": image_path.relative_to(layout.root).as_posix(),
        "width": cfg.width,
        "height": cfg.height,
        "scene": params.to_dict(),
        "camera": camera_record(frame),
        "instances": instances,
    }
    atomic_write_json(layout.record(stem), record, indent=None, fsync=False)
    return record


def open_simulator(cfg: GenConfig) -> Simulator:
    """A Simulator for ``cfg``'s scene and resolution.

    The Simulator imports albumentations without torch and without its online version check
    (see ``wtkit.sim.effects.import_albumentations``), so a worker stays light.
    """
    return Simulator(cfg.scene, cfg.width, cfg.height)


def peak_rss_mb() -> float:
    """Peak resident memory of this process in MiB (Linux reports kB, macOS bytes)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 1024 / 1024 if os.uname().sysname == "Darwin" else peak / 1024


# ----------------------------------------------------------------------------- worker processes

_STATE: dict[str, Any] = {}


def init_worker(cfg: GenConfig, root: str) -> None:
    """Pool initializer: one Simulator per worker process, reused for every image."""
    cv2.setNumThreads(1)
    sim = open_simulator(cfg)
    _STATE.update(cfg=cfg, layout=Layout(Path(root), cfg.image_suffix), sim=sim)


def make_counted(sim: Simulator, cfg: GenConfig, layout: Layout, index: int, split: int) -> tuple[int, int, float]:
    """:func:`make_image`, returning ``(index, labelled instances, CPU seconds of this process)``."""
    t0 = time.process_time()
    rec = make_image(sim, cfg, layout, index, split)
    return index, sum(1 for i in rec["instances"] if i["labelled"]), time.process_time() - t0


def work(task: tuple[int, int]) -> tuple[int, int, float, float]:
    """Pool task: make one image; return ``(index, labels, CPU seconds, peak RSS MiB)`` for the parent."""
    index, split = task
    return *make_counted(_STATE["sim"], _STATE["cfg"], _STATE["layout"], index, split), peak_rss_mb()


@contextlib.contextmanager
def one_opencv_thread() -> Iterator[None]:
    """Run the block with OpenCV single-threaded (one rendering process = one core), then restore."""
    before = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        cv2.setNumThreads(before)
