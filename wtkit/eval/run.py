"""``wtkit eval --map`` as a library call: read a split, get predictions (a detector or a
COCO-results file), score them, and write the requested artefacts.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from wtkit.config import check_value
from wtkit.detect.settings import DetectorSettings
from wtkit.errors import ConfigError
from wtkit.eval.figures import check_examples, save_error_figures
from wtkit.eval.inputs import GroundTruth, Predictions, load_ground_truth
from wtkit.eval.metrics import EvalResult, evaluate
from wtkit.fsio import atomic_write_json

#: YOLOv5 val.py's inference settings for mAP: confidence and IoU thresholds of NMS, detections kept
#: per image, and the default input size.
VAL_CONF = 0.001
VAL_IOU = 0.6
VAL_MAX_DET = 300
VAL_IMGSZ = 640

log = logging.getLogger(__name__)

StageProgress = Callable[[str, int, int], None]
"""``progress(stage, done, total)``; stages are ``"labels"`` and ``"inference"``."""


@dataclass(frozen=True)
class MapEvalConfig:
    """Settings of a mAP evaluation.

    Exactly one of ``weights`` and ``predictions`` is given.
    """

    data: Path
    """The dataset's ``data.yaml`` (any YOLOv5-format dataset)."""
    split: str = "val"
    """Split to score: ``train``, ``val`` or ``test``."""
    detector: DetectorSettings | None = None
    """The detector to run on the split (``wtkit eval --map`` gives YOLOv5 val.py's NMS settings:
    conf :data:`VAL_CONF`, iou :data:`VAL_IOU`, max_det 300, and imgsz 640 unless told)."""
    predictions: Path | None = None
    """COCO-results JSON to score instead of running a detector."""
    batch: int = 16
    """Images per forward pass (``weights`` only)."""
    strict: bool = False
    """Refuse predictions for images that are not in the split (instead of dropping them)."""
    json_out: Path | None = None
    """Write the metrics report (JSON) here."""
    plots: Path | None = None
    """Write PR / F1 curves, confusion matrix and example images into this folder."""
    save_predictions: Path | None = None
    """Write the scored predictions as COCO-results JSON here."""
    error_figures: Path | None = None
    """Write ``false_positives.png``, ``misses.png`` and (with ``examples``) ``examples.png``, small
    palette PNGs of the detector's mistakes (:mod:`wtkit.eval.figures`), into this folder."""
    examples: tuple[str, ...] = ()
    """Image ids (file stems) drawn in ``error_figures``'s ``examples.png``, in this order."""

    def __post_init__(self) -> None:
        if (self.detector is None) == (self.predictions is None):
            raise ConfigError("give exactly one of --weights (run a detector) and --predictions (score a file)")
        if self.examples and self.error_figures is None:
            raise ConfigError("--example: needs --error-figures (the folder examples.png is written to)")
        same = self.plots is not None and self.error_figures is not None
        if same and self.examples and Path(self.plots).resolve() == Path(self.error_figures).resolve():
            raise ConfigError(
                f"--error-figures: {self.error_figures} is also --plots, and both write examples.png "
                "(expected another folder)"
            )
        if self.split not in ("train", "val", "test"):
            raise ConfigError(f"split: expected one of 'train', 'val', 'test', got {self.split!r}")
        check_value("batch", self.batch, 1)


@dataclass(frozen=True)
class MapEvalReport:
    """Outcome of :func:`run_map_eval`.

    Attributes:
        result: the metrics.
        written: files written (report, plots, predictions).
        seconds: wall time of loading + inference + scoring (plots excluded).
        device: where inference ran (None when scoring a file).
    """

    result: EvalResult
    written: tuple[Path, ...]
    seconds: float
    device: str | None


def report_path(path: str | os.PathLike) -> str:
    """A file path as a report records it: as given when relative, relative to the current folder
    when it lies under it, else absolute. A hub name or URL (``weights``) stays as given.

    So reports written in a checkout and committed name no machine path.
    """
    given = os.fspath(path)
    p = Path(given)
    if not p.is_absolute():
        return given
    here = Path.cwd().resolve()
    for candidate in (p, p.resolve()):
        if candidate.is_relative_to(here):
            return candidate.relative_to(here).as_posix()
    return given


def predict_split(
    detector,
    gt: GroundTruth,
    batch: int,
    progress: Callable[[int, int], None] | None = None,
) -> Predictions:
    """Run a detector over the images of ``gt`` with YOLOv5 ``val.py``'s preprocessing.

    The training validation's implementation (:func:`wtkit.detect.rect.predict_rect`):
    images sorted by aspect ratio into batches of ``batch``, each batch letterboxed to
    ``ceil(imgsz · ratio / 32 + 0.5) · 32`` (``wtkit detect`` pads to the smallest multiple of 32
    instead). Only one batch of images is in memory at a time; the detections are kept (they are
    needed for scoring).

    Args:
        detector: a :class:`wtkit.detect.Detector`.
        gt: ground truth built from a dataset (its ``paths`` are read; its ``sizes`` used).
        batch: images per forward pass.
        progress: ``progress(done, total)`` after each batch.
    """
    from wtkit.detect.rect import predict_rect

    if any(p is None for p in gt.paths):
        raise ValueError("predict_split needs a GroundTruth built from image files")
    sizes = [(int(w), int(h)) for w, h in gt.sizes.tolist()]
    return Predictions.from_list(gt, predict_rect(detector, gt.paths, sizes, batch, progress=progress))


def run_map_eval(cfg: MapEvalConfig, progress: StageProgress | None = None) -> MapEvalReport:
    """Evaluate a detector or a predictions file on a dataset split.

    Outputs are written atomically, predictions (``save_predictions``) first, so a failure while
    scoring or plotting never loses the inference.

    Raises:
        ConfigError / DataError / WeightsError: bad settings, dataset, predictions or weights.
    """
    t0 = time.perf_counter()
    stage = (lambda done, total: progress("labels", done, total)) if progress else None
    need_images = cfg.detector is not None or cfg.plots is not None or cfg.error_figures is not None
    gt, spec = load_ground_truth(cfg.data, cfg.split, progress=stage, need_images=need_images)
    check_examples(gt, cfg.examples)  # before the inference
    device = None
    if cfg.predictions is not None:
        preds = Predictions.from_coco_json(cfg.predictions, gt, spec.nc, strict=cfg.strict)
    else:
        if cfg.detector.conf > VAL_CONF:
            log.warning("conf %.3g > %g: mAP is underestimated (YOLOv5 evaluates at %g)", cfg.detector.conf,
                        VAL_CONF, VAL_CONF)
        detector = cfg.detector.build(multi_label=True)
        device = str(detector.device)
        if detector.nc != spec.nc:
            raise ConfigError(
                f"{cfg.detector.weights}: the detector has {detector.nc} classes, {spec.yaml_path.name} has {spec.nc}"
            )
        if tuple(detector.names) != spec.names:
            log.warning("class names differ: detector %s, dataset %s", list(detector.names), list(spec.names))
        stage = (lambda done, total: progress("inference", done, total)) if progress else None
        preds = predict_split(detector, gt, cfg.batch, progress=stage)
    written: list[Path] = []
    if cfg.save_predictions is not None:
        written.append(atomic_write_json(cfg.save_predictions, preds.to_coco_results(gt), indent=None))
    result = evaluate(gt, preds, spec.names)
    seconds = time.perf_counter() - t0
    if cfg.json_out is not None:
        report = result.to_json()
        ran = cfg.detector
        report["run"] = {
            "data": report_path(cfg.data),
            "split": cfg.split,
            "weights": report_path(ran.weights) if ran is not None else None,
            "predictions": report_path(cfg.predictions) if cfg.predictions is not None else None,
            "imgsz": ran.imgsz if ran is not None else VAL_IMGSZ,
            "conf": ran.conf if ran is not None else VAL_CONF,
            "iou": ran.iou if ran is not None else VAL_IOU,
            "max_det": ran.max_det if ran is not None else VAL_MAX_DET,
            "device": device,
            "seconds": round(seconds, 3),
        }
        written.append(atomic_write_json(cfg.json_out, report))
    if cfg.plots is not None:
        from wtkit.eval.plots import save_eval_plots

        written.extend(save_eval_plots(cfg.plots, gt, preds, result))
    if cfg.error_figures is not None:
        written.extend(save_error_figures(cfg.error_figures, gt, preds, spec.names, cfg.examples))
    return MapEvalReport(result=result, written=tuple(written), seconds=seconds, device=device)
