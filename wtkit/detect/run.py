"""Run a detector over a source (image, folder, glob or video) and write the results.

Outputs in the run folder: annotated images (or an annotated ``.mp4`` per video), optional YOLO
``labels/<stem>.txt`` (``cls cx cy w h [conf]`` normalised) and a COCO-results
``predictions.json`` (``image_id`` = file stem, ``category_id`` = class index, ``bbox`` =
[x, y, w, h] pixels, ``score``). Every file is written atomically. An unreadable file inside a
folder or glob is skipped with a warning and counted.
"""

from __future__ import annotations

import glob as _glob
import logging
import os
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wtkit.config import check_value
from wtkit.detect.settings import DetectorSettings
from wtkit.errors import ConfigError, DataError
from wtkit.fsio import atomic_write_bytes, atomic_write_json, atomic_write_text, next_run_dir

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = frozenset({".bmp", ".jpg", ".jpeg", ".png", ".tif", ".tiff", ".webp", ".pgm", ".ppm"})
VIDEO_SUFFIXES = frozenset({".mp4", ".avi", ".mov", ".mkv", ".m4v", ".mpg", ".mpeg", ".wmv"})

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class DetectConfig:
    """Settings of ``wtkit detect``."""

    source: str
    """Image file, folder (its images and videos, not recursive), glob pattern or video file."""
    detector: DetectorSettings
    """The detector: weights (checkpoint path, hub name or URL), imgsz, conf, iou, max_det, device, compile."""
    out: str | None = None
    """Output folder; None → runs/detect/exp, exp2, … (a new one per run)."""
    save_images: bool = True
    """Write annotated images / videos."""
    save_txt: bool = False
    """Write YOLO txt predictions to <out>/labels/."""
    save_conf: bool = False
    """Append the confidence to each txt row."""
    save_json: bool = False
    """Write COCO-results <out>/predictions.json."""
    batch: int = 8
    """Images per forward pass."""
    line_width: int | None = None
    """Box line width in pixels; None scales with the image."""
    weights_dir: str | None = None
    """Cache folder for hub downloads (else $WTKIT_WEIGHTS_DIR or torch.hub's)."""
    def __post_init__(self) -> None:
        check_value("batch", self.batch, 1, 1024)
        if self.line_width is not None:
            check_value("line_width", self.line_width, 1, 100)


@dataclass(frozen=True)
class DetectSummary:
    """What a run did."""

    out_dir: Path
    images: int
    """Images (and video frames) processed."""
    detections: int
    skipped: int
    """Files that could not be read."""
    per_class: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    written: tuple[str, ...] = ()
    """Outputs written, relative to ``out_dir`` (images/videos, labels folder, predictions.json)."""


def collect_sources(source: str) -> tuple[list[Path], list[Path]]:
    """Images and videos named by ``source`` (file, folder or glob), each list sorted.

    Raises:
        DataError: Nothing matches.
    """
    path = Path(source).expanduser()
    if path.is_file():
        return ([], [path]) if path.suffix.lower() in VIDEO_SUFFIXES else ([path], [])
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.is_file())
    elif any(ch in source for ch in "*?["):
        files = sorted(Path(p) for p in _glob.glob(os.path.expanduser(source), recursive=True) if Path(p).is_file())
    else:
        raise DataError(f"source {source!r}: no such file or folder, and not a glob pattern")
    images = [p for p in files if p.suffix.lower() in IMAGE_SUFFIXES]
    videos = [p for p in files if p.suffix.lower() in VIDEO_SUFFIXES]
    if not images and not videos:
        raise DataError(f"source {source!r}: no images ({', '.join(sorted(IMAGE_SUFFIXES))}) or videos found")
    return images, videos


def _palette(index: int) -> tuple[int, int, int]:
    """A fixed, distinct BGR colour per class id."""
    hues = (0, 30, 60, 100, 140, 170, 15, 45, 80, 120, 155)
    hue = hues[index % len(hues)]
    import cv2

    hsv = np.uint8([[[hue, 220, 255 if index < len(hues) else 170]]])
    b, g, r = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0, 0].tolist()
    return int(b), int(g), int(r)


def to_display(img: np.ndarray) -> np.ndarray:
    """An 8-bit BGR copy of any supported image (grey, BGRA, 16-bit, float 0..1) for drawing."""
    import cv2

    if img.dtype == np.uint16:
        img = (img / 257.0).round().astype(np.uint8)
    elif img.dtype.kind == "f":
        img = (np.clip(img, 0, 1) * 255).round().astype(np.uint8)
    if img.ndim == 2 or img.shape[2] == 1:
        return cv2.cvtColor(img.reshape(img.shape[:2]), cv2.COLOR_GRAY2BGR)
    if img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    return img.copy()


def draw_detections(img_bgr: np.ndarray, det, line_width: int | None = None) -> np.ndarray:
    """Draw boxes and ``name conf`` labels of a :class:`~wtkit.detect.infer.Detections` on a BGR image."""
    import cv2

    out = to_display(img_bgr)
    h, w = out.shape[:2]
    lw = line_width or max(round((h + w) / 2 * 0.003), 2)
    font_scale = lw / 3
    for (x1, y1, x2, y2), score, c in zip(det.xyxy.tolist(), det.conf.tolist(), det.cls.tolist(), strict=True):
        color = _palette(int(c))
        p1, p2 = (int(round(x1)), int(round(y1))), (int(round(x2)), int(round(y2)))
        cv2.rectangle(out, p1, p2, color, lw, cv2.LINE_AA)
        label = f"{det.names[int(c)]} {score:.2f}"
        (tw, th), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, font_scale, max(lw - 1, 1))
        above = p1[1] - th - 3 >= 0
        y_text = p1[1] - 2 if above else p1[1] + th + 2
        top_left = (p1[0], p1[1] - th - 3) if above else (p1[0], p1[1])
        cv2.rectangle(out, top_left, (p1[0] + tw, top_left[1] + th + 3), color, -1, cv2.LINE_AA)
        ink = (0, 0, 0) if 0.114 * color[0] + 0.587 * color[1] + 0.299 * color[2] > 140 else (255, 255, 255)
        cv2.putText(out, label, (p1[0], y_text), cv2.FONT_HERSHEY_SIMPLEX, font_scale, ink, max(lw - 1, 1),
                    cv2.LINE_AA)
    return out


class _Writer:
    """Collects outputs of one run: annotated images, YOLO txt rows and COCO results."""

    def __init__(self, cfg: DetectConfig, out_dir: Path) -> None:
        self.cfg = cfg
        self.out_dir = out_dir
        self.coco: list[dict] = []
        self.per_class: Counter[str] = Counter()
        self.detections = 0
        self.used: set[str] = set()
        self.written: list[str] = []

    def unique_stem(self, stem: str) -> str:
        name, n = stem, 2
        while name in self.used:
            name = f"{stem}_{n}"
            n += 1
        self.used.add(name)
        return name

    def record(self, stem: str, det) -> None:
        self.detections += len(det)
        self.per_class.update(det.class_names)
        if self.cfg.save_json:
            self.coco.extend(det.to_coco(stem))
        if self.cfg.save_txt:
            lines = det.to_yolo_lines(with_conf=self.cfg.save_conf)
            atomic_write_text(self.out_dir / "labels" / f"{stem}.txt", "".join(f"{ln}\n" for ln in lines))

    def image(self, stem: str, suffix: str, img: np.ndarray, det) -> None:
        import cv2

        self.record(stem, det)
        if not self.cfg.save_images:
            return
        suffix = suffix if suffix.lower() in IMAGE_SUFFIXES else ".png"
        ok, buf = cv2.imencode(suffix, draw_detections(img, det, self.cfg.line_width))
        if not ok:
            suffix = ".png"
            ok, buf = cv2.imencode(suffix, draw_detections(img, det, self.cfg.line_width))
        atomic_write_bytes(self.out_dir / f"{stem}{suffix}", buf.tobytes())
        self.written.append(f"{stem}{suffix}")


def _read_images(paths: list[Path], skipped: list[str]) -> Iterator[tuple[Path, np.ndarray]]:
    from wtkit.detect.infer import read_image

    for path in paths:
        try:
            yield path, read_image(path)
        except DataError as exc:
            log.warning("skipping %s: %s", path, exc)
            skipped.append(str(path))


def _run_video(detector, path: Path, writer: _Writer, cfg: DetectConfig, progress: Progress | None,
               done: int, total: int) -> tuple[int, bool]:
    """Annotate one video (frames in batches); returns (frames processed, opened)."""
    import cv2

    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        return 0, False
    fps = cap.get(cv2.CAP_PROP_FPS) or 25.0
    stem = writer.unique_stem(path.stem)
    tmp = writer.out_dir / f".{stem}.mp4.tmp.mp4"
    vw = None
    frames = 0
    try:
        while True:
            batch = []
            while len(batch) < cfg.batch:
                ok, frame = cap.read()
                if not ok:
                    break
                batch.append(frame)
            if not batch:
                break
            for frame, det in zip(batch, detector.predict(batch, channels="bgr"), strict=True):
                writer.record(f"{stem}_{frames}", det)
                if cfg.save_images:
                    if vw is None:
                        h, w = frame.shape[:2]
                        vw = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
                    vw.write(draw_detections(frame, det, cfg.line_width))
                frames += 1
            if progress is not None:
                progress(done + frames, max(total, done + frames))
    finally:
        cap.release()
        if vw is not None:
            vw.release()
    if vw is not None:
        os.replace(tmp, writer.out_dir / f"{stem}.mp4")
        writer.written.append(f"{stem}.mp4")
    return frames, True


def _frame_count(path: Path) -> int:
    import cv2

    cap = cv2.VideoCapture(str(path))
    try:
        return max(int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0), 0)
    finally:
        cap.release()


def run_detect(cfg: DetectConfig, progress: Progress | None = None) -> DetectSummary:
    """Detect on every image/frame of ``cfg.source`` and write the outputs.

    Args:
        cfg: The run's settings.
        progress: Called as ``progress(done, total)`` after each batch (total counts video frames).

    Raises:
        DataError: The source names no readable image or video.
        WeightsError: The weights cannot be loaded.
    """
    images, videos = collect_sources(cfg.source)
    out_dir = Path(cfg.out) if cfg.out else next_run_dir(Path("runs") / "detect", "exp")
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"out: {out_dir} exists and is not a folder")
    detector = cfg.detector.build(weights_dir=cfg.weights_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    writer = _Writer(cfg, out_dir)
    skipped: list[str] = []
    total = len(images) + sum(_frame_count(v) for v in videos)
    done = 0
    reader = _read_images(images, skipped)
    while True:
        chunk = [item for _, item in zip(range(cfg.batch), reader, strict=False)]
        if not chunk:
            break
        dets = detector.predict([img for _, img in chunk])
        for (path, img), det in zip(chunk, dets, strict=True):
            writer.image(writer.unique_stem(path.stem), path.suffix, img, det)
        done += len(chunk)
        if progress is not None:
            progress(done, total)
    for video in videos:
        frames, opened = _run_video(detector, video, writer, cfg, progress, done, total)
        if not opened:
            log.warning("skipping %s: cannot open the video", video)
            skipped.append(str(video))
        done += frames
    if progress is not None:
        progress(done, done)
    if done == 0:
        raise DataError(f"source {cfg.source!r}: none of the {len(skipped)} file(s) could be read")
    if cfg.save_json:
        atomic_write_json(out_dir / "predictions.json", writer.coco, indent=None)
        writer.written.append("predictions.json")
    if cfg.save_txt:
        writer.written.append("labels/")
    if skipped:
        log.warning("%d file(s) skipped (unreadable): %s", len(skipped), ", ".join(skipped[:5]))
    return DetectSummary(
        out_dir=out_dir,
        images=done,
        detections=writer.detections,
        skipped=len(skipped),
        per_class=dict(sorted(writer.per_class.items())),
        seconds=time.perf_counter() - t0,
        written=tuple(writer.written),
    )
