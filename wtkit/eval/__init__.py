"""Detection metrics: the COCO protocol (faster-coco-eval) and the YOLOv5 protocol (pure numpy).

The library entry point is :func:`evaluate`::

    from wtkit.data.yolo import load_data_yaml
    from wtkit.eval import GroundTruth, Predictions, evaluate

    spec = load_data_yaml("data.yaml")
    gt = GroundTruth.from_dataset(spec, "val")
    preds = Predictions.from_coco_json("predictions.json", gt, spec.nc)
    result = evaluate(gt, preds, spec.names)
    result.coco.map, result.yolo.map50, result.fitness, result.to_json()
"""

from wtkit.eval.coco_protocol import CocoMetrics
from wtkit.eval.inputs import GroundTruth, Predictions
from wtkit.eval.metrics import ClassMetrics, EvalResult, YoloMetrics, evaluate

__all__ = [
    "ClassMetrics",
    "CocoMetrics",
    "EvalResult",
    "GroundTruth",
    "Predictions",
    "YoloMetrics",
    "evaluate",
]
