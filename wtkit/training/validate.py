"""Per-epoch validation of a detector during training: inference on a validation loader, NMS,
boxes mapped back to the original images, then the evaluation library's metrics.

Runs the YOLOv5 ``val.py`` settings by default (confidence 0.001, IoU 0.6, multi-label NMS, up to
300 detections per image) so mAP is comparable with the reference's training logs.

The preprocessing is ``val.py``'s (:class:`~wtkit.training.dataset.YoloDataset` with ``rect=True``,
which loads and letterboxes with :mod:`wtkit.detect.rect`), the same as ``wtkit eval --map
--weights`` (:func:`wtkit.detect.rect.predict_rect`): images sorted by aspect ratio into batches,
each batch letterboxed (no enlarging) to ``ceil(imgsz · ratio / stride + 0.5) · stride``, boxes
mapped back with :func:`wtkit.detect.boxes.scale_boxes`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from wtkit.detect.boxes import scale_boxes, xywhn_to_xyxy
from wtkit.eval.inputs import GroundTruth, Predictions, image_ids
from wtkit.eval.metrics import EvalResult, evaluate
from wtkit.training.dataset import YoloDataset


@dataclass(frozen=True)
class ValOutput:
    """Validation metrics of one pass.

    Attributes:
        result: the evaluation library's result (COCO and YOLOv5 protocols).
        loss: [3] mean (box, obj, cls) loss per batch on the validation images, when a loss was given.
        seconds: wall time of the pass.
        first_batch: (images uint8 [B,3,H,W], letterbox-space detections per image [n, 6]) for plotting.
    """

    result: EvalResult
    loss: np.ndarray | None
    seconds: float
    first_batch: tuple[torch.Tensor, list[torch.Tensor]] | None

    @property
    def metrics(self) -> dict[str, float]:
        """The YOLOv5-protocol headline numbers and fitness."""
        y = self.result.yolo
        return {"precision": y.precision, "recall": y.recall, "map50": y.map50, "map50_95": y.map,
                "fitness": self.result.fitness}


def ground_truth(dataset: YoloDataset, ids: Sequence[str] | None = None) -> GroundTruth:
    """The dataset's labels as evaluation ground truth (xyxy pixels of the original images).

    ``ids``: the images' ids (default :func:`~wtkit.eval.inputs.image_ids` of ``dataset.images``).
    """
    items = []
    ids = image_ids(dataset.images) if ids is None else ids
    for image_id, lb, (w, h) in zip(ids, dataset.labels, dataset.sizes, strict=True):
        xyxy = xywhn_to_xyxy(lb[:, 1:5], w, h).astype(np.float64)
        xyxy[:, 0::2] = xyxy[:, 0::2].clip(0, w)
        xyxy[:, 1::2] = xyxy[:, 1::2].clip(0, h)
        items.append((image_id, w, h, xyxy, lb[:, 0].astype(np.int64)))
    return GroundTruth.from_arrays(items)


@torch.no_grad()
def validate(
    model: nn.Module,
    loader: torch.utils.data.DataLoader,
    names: Sequence[str],
    device: torch.device,
    loss_fn: Callable | None = None,
    conf: float = 0.001,
    iou: float = 0.6,
    max_det: int = 300,
    gt: GroundTruth | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> ValOutput:
    """Score ``model`` on a validation loader built over a :class:`YoloDataset` (``rect=True``).

    Args:
        model: a YOLOv5 module (switched to eval mode; the caller restores train mode).
        loader: yields ``(images uint8, targets [n, 6], infos)`` batches.
        names: class names.
        device: where to run.
        loss_fn: optional training loss, applied to the raw maps for a validation loss.
        conf, iou, max_det: NMS settings.
        gt: the ground truth (built from ``loader.dataset`` when None).
        progress: ``progress(batch, batches)`` after each batch.
    """
    from wtkit.detect import nms

    t0 = time.perf_counter()
    model.eval()
    ids = image_ids(loader.dataset.images)
    if gt is None:
        gt = ground_truth(loader.dataset, ids)
    id_of = dict(zip(map(str, loader.dataset.images), ids, strict=True))
    per_image: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    loss_sum = torch.zeros(3)
    n_batches = 0
    first = None
    total = len(loader)
    for bi, (images, targets, infos) in enumerate(loader):
        x = images.to(device, non_blocking=True).float() / 255
        decoded, raw = model(x)
        if loss_fn is not None:
            loss_sum += loss_fn([r.float() for r in raw], targets.to(device))[1].cpu()
        dets = nms(decoded.float(), conf_thres=conf, iou_thres=iou, multi_label=True, max_det=max_det)
        for det, info in zip(dets, infos, strict=True):
            xyxy = scale_boxes(det[:, :4].double().cpu().numpy(), info)  # original-image pixels, clipped
            per_image[id_of[str(info.path)]] = (xyxy, det[:, 4].double().cpu().numpy(), det[:, 5].long().cpu().numpy())
        if first is None:
            first = (images, [d.cpu() for d in dets])
        n_batches += 1
        if progress is not None:
            progress(bi + 1, total)
    preds = Predictions.from_arrays(gt, per_image)
    result = evaluate(gt, preds, tuple(names))
    loss = (loss_sum / max(n_batches, 1)).numpy() if loss_fn is not None else None
    return ValOutput(result=result, loss=loss, seconds=time.perf_counter() - t0, first_batch=first)
