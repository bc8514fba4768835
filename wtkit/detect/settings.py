"""The detector's inference settings, declared and checked once.

``wtkit detect`` (:class:`~wtkit.detect.run.DetectConfig`), ``wtkit eval --map``
(:class:`~wtkit.eval.run.MapEvalConfig`) and the inspection environment
(:meth:`wtkit.rl.config.EnvConfig.detector_settings`) hold a :class:`DetectorSettings` and build
their :class:`~wtkit.detect.infer.Detector` from it; the weights themselves are checked when the
detector is built (:func:`wtkit.detect.weights.load_model` or the ONNX backend: a local file, a
hub name or a URL).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from wtkit.config import check_device, check_value
from wtkit.errors import ConfigError

#: Thread counts accepted for the detector's torch/onnxruntime work.
MAX_THREADS = 256


@dataclass(frozen=True)
class DetectorSettings:
    """What a detector is and how it runs.

    Attributes:
        weights: Checkpoint path (``.pt`` or ``.onnx``), hub name (``yolov5s``) or URL.
        imgsz: Inference size in pixels (long side; rounded up to a multiple of the stride).
        conf: Confidence threshold of NMS.
        iou: IoU threshold of NMS.
        max_det: Most detections kept per image.
        device: ``auto`` (CUDA when available), ``cpu``, ``cuda`` or ``cuda:N``.
        compile: Run the network through ``torch.compile``.
        threads: torch intra-op threads to set before building (None: leave the process's setting).
    """

    weights: str
    imgsz: int = 640
    conf: float = 0.25
    iou: float = 0.45
    max_det: int = 300
    device: str = "auto"
    compile: bool = False
    threads: int | None = None

    def __post_init__(self) -> None:
        if isinstance(self.weights, os.PathLike):
            object.__setattr__(self, "weights", os.fspath(self.weights))
        if not isinstance(self.weights, str):
            raise ConfigError(f"weights: expected a path, hub name or URL, got {self.weights!r}")
        check_value("imgsz", self.imgsz, 32, 8192)
        check_value("conf", self.conf, 0.0, 1.0)
        check_value("iou", self.iou, 0.0, 1.0)
        check_value("max_det", self.max_det, 1)
        check_device("device", self.device)
        if self.threads is not None:
            check_value("threads", self.threads, 1, MAX_THREADS)

    def build(self, **options: Any) -> Any:
        """The :class:`~wtkit.detect.infer.Detector` of these settings (``options``: its other keyword
        arguments, e.g. ``multi_label`` or ``weights_dir``). Sets torch's thread count first when
        ``threads`` is given.

        Raises:
            WeightsError: missing, unreadable or foreign weights.
            ConfigError: a device that is not there.
        """
        from wtkit.detect.infer import Detector

        if self.threads is not None:
            import torch

            torch.set_num_threads(self.threads)
        return Detector(self.weights, imgsz=self.imgsz, conf=self.conf, iou=self.iou, max_det=self.max_det,
                        device=self.device, compile=self.compile, **options)
