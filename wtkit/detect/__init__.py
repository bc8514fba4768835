"""Clean-room YOLOv5 detector: model, weights (hub download, safe loading), NMS and inference.

The inference library; the training recipe that makes its weights is :mod:`wtkit.training`.

Attributes are imported lazily (PEP 562), so ``import wtkit.detect`` does not import torch.

Public API:
    YOLOv5: the network (sizes n/s/m/l/x), :mod:`wtkit.detect.model`.
    load_model, load_checkpoint, save_checkpoint, transfer_state_dict, freeze: :mod:`wtkit.detect.weights`.
    nms: :mod:`wtkit.detect.postprocess` (named so the submodule never shadows the function).
    Detector, Detections: :mod:`wtkit.detect.infer`.
    predict_rect: a Detector over image files in ``val.py``'s rect batches, :mod:`wtkit.detect.rect`.
    letterbox, scale_boxes: :mod:`wtkit.detect.boxes`, the one home of box formats and letterbox.
"""

from __future__ import annotations

from wtkit.lazy import lazy_exports

_EXPORTS: dict[str, str] = {
    "YOLOv5": "wtkit.detect.model",
    "load_model": "wtkit.detect.weights",
    "load_checkpoint": "wtkit.detect.weights",
    "save_checkpoint": "wtkit.detect.weights",
    "transfer_state_dict": "wtkit.detect.weights",
    "freeze": "wtkit.detect.weights",
    "nms": "wtkit.detect.postprocess",
    "Detector": "wtkit.detect.infer",
    "Detections": "wtkit.detect.infer",
    "predict_rect": "wtkit.detect.rect",
    "letterbox": "wtkit.detect.boxes",
    "scale_boxes": "wtkit.detect.boxes",
    "HUB_WEIGHTS": "wtkit.detect.pretrained",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
