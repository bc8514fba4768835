"""Non-maximum suppression over decoded YOLOv5 predictions (the reference's semantics).

Shared by :class:`~wtkit.detect.infer.Detector`, the evaluator and the RL perception. Unlike the
reference there is no wall-clock limit: every image of a batch is always processed.
"""

from __future__ import annotations

import torch
import torchvision

from wtkit.detect.boxes import xywh2xyxy
from wtkit.errors import ConfigError

MAX_NMS_CANDIDATES = 30_000  # boxes entering torchvision NMS per image, highest confidence first


def nms(
    pred: torch.Tensor,
    conf_thres: float = 0.25,
    iou_thres: float = 0.45,
    multi_label: bool = False,
    agnostic: bool = False,
    max_det: int = 300,
    classes: list[int] | tuple[int, ...] | None = None,
) -> list[torch.Tensor]:
    """Filter and suppress decoded predictions.

    Per image: rows with objectness > ``conf_thres`` are candidates; confidence = obj × cls;
    with ``multi_label`` every (box, class) pair above the threshold is kept (if nc > 1), otherwise
    the best class only; optional class filter; at most 30 000 candidates by confidence; IoU
    suppression per class (``torchvision.ops.batched_nms``) or across classes (``agnostic``);
    at most ``max_det`` detections, sorted by confidence descending.

    Args:
        pred: ``[B, N, 5 + nc]`` decoded output of the model (xywh pixels, obj, class scores).
        conf_thres: Confidence threshold in [0, 1] (strictly greater passes).
        iou_thres: IoU threshold in [0, 1] above which a lower-scored box is suppressed.
        multi_label: Keep several classes per box.
        agnostic: Suppress across classes.
        max_det: Maximum detections per image.
        classes: Keep only these class ids.

    Returns:
        One float tensor ``[n, 6]`` per image: x1, y1, x2, y2 (pixels of the model input), conf, cls.
    """
    if not 0.0 <= conf_thres <= 1.0:
        raise ConfigError(f"conf_thres: got {conf_thres}, expected a value in [0, 1]")
    if not 0.0 <= iou_thres <= 1.0:
        raise ConfigError(f"iou_thres: got {iou_thres}, expected a value in [0, 1]")
    if max_det < 1:
        raise ConfigError(f"max_det: got {max_det}, expected >= 1")
    if isinstance(pred, tuple | list):  # tolerate the model's (decoded, raw) eval output
        pred = pred[0]
    if pred.ndim != 3 or pred.shape[-1] < 6:
        raise ValueError(f"expected predictions [B, N, 5 + nc], got {tuple(pred.shape)}")
    nc = pred.shape[-1] - 5
    multi_label = multi_label and nc > 1
    class_filter = None if classes is None else torch.tensor(list(classes), device=pred.device)
    out: list[torch.Tensor] = []
    for x in pred:
        x = x[x[:, 4] > conf_thres]
        if not x.shape[0]:
            out.append(pred.new_zeros((0, 6)))
            continue
        scores = x[:, 5:] * x[:, 4:5]
        box = xywh2xyxy(x[:, :4])
        if multi_label:
            i, j = (scores > conf_thres).nonzero(as_tuple=True)
            det = torch.cat((box[i], scores[i, j, None], j[:, None].to(x.dtype)), 1)
        else:
            conf, j = scores.max(1, keepdim=True)
            det = torch.cat((box, conf, j.to(x.dtype)), 1)[conf.view(-1) > conf_thres]
        if class_filter is not None:
            det = det[(det[:, 5:6] == class_filter).any(1)]
        if not det.shape[0]:
            out.append(pred.new_zeros((0, 6)))
            continue
        det = det[det[:, 4].argsort(descending=True)[:MAX_NMS_CANDIDATES]]
        boxes, conf = det[:, :4].float(), det[:, 4].float()
        if agnostic:
            keep = torchvision.ops.nms(boxes, conf, iou_thres)
        else:
            keep = torchvision.ops.batched_nms(boxes, conf, det[:, 5].long(), iou_thres)
        out.append(det[keep[:max_det]])
    return out
