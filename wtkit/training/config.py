"""The settings of one detector training run (:class:`TrainConfig`) and their checks.

Imports neither torch nor the data readers, so a configuration can be built and checked (by the
command line, or from a checkpoint's ``args`` on resume) before any heavy import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from wtkit.config import check_device, check_value
from wtkit.errors import ConfigError


@dataclass(frozen=True)
class TrainConfig:
    """Everything one training run needs (the CLI options of ``wtkit train-detector``)."""

    data: str
    """Path of the dataset's ``data.yaml`` (YOLOv5 format; ``train`` and ``val`` splits)."""
    weights: str = "yolov5s"
    """Initial weights: a hub name (``yolov5s``), a checkpoint path, or ``scratch``."""
    cfg: str | None = None
    """Model size (``yolov5n`` … ``yolov5x``) or a model YAML (``nc``, ``size`` or the multiples)."""
    hyp: str | None = None
    """Hyperparameter YAML (default: ``wtkit/training/hyp_scratch_low.yaml``)."""
    epochs: int = 50
    imgsz: int = 640
    """Training and validation image size in pixels (a multiple of 32)."""
    batch: int = 16
    """Images per batch over all processes."""
    freeze: int = 10
    """Freeze layers 0 … freeze-1 (10 = the backbone incl. SPPF; 0 = train everything)."""
    device: str = "auto"
    """``auto``, ``cpu``, ``cuda`` or ``cuda:N``."""
    workers: int = 2
    """DataLoader worker processes per process."""
    project: str = "runs/detect"
    name: str = "exp"
    exist_ok: bool = False
    """Reuse ``project/name`` instead of making ``name2``, ``name3``, …"""
    resume: str | None = None
    """``latest`` (newest ``last.pt`` under ``project``) or a ``last.pt`` path; other fields then come
    from the checkpoint (except ``device`` and ``workers``)."""
    patience: int = 20
    """Stop after this many epochs without a better fitness (0 = never)."""
    seed: int = 0
    cache: Literal["ram", "disk"] | None = None
    """Keep resized training images in RAM, or as ``.npy`` files beside the images."""
    close_mosaic: int = 10
    """Turn mosaic off for the last this-many epochs."""
    optimizer: Literal["SGD", "Adam", "AdamW"] = "SGD"
    cos_lr: bool = False
    label_smoothing: float = 0.0
    val_conf: float = 0.001
    val_iou: float = 0.6
    plots: bool = True
    tensorboard: bool = True

    def __post_init__(self) -> None:
        for name, lo in (("epochs", 1), ("batch", 1), ("workers", 0), ("patience", 0), ("close_mosaic", 0)):
            check_value(name, getattr(self, name), lo=lo)
        check_value("freeze", self.freeze, lo=0, hi=24)
        check_value("imgsz", self.imgsz, lo=64)
        if self.imgsz % 32:
            raise ConfigError(f"imgsz: {self.imgsz} is not a multiple of 32 (try {math.ceil(self.imgsz / 32) * 32})")
        check_value("label_smoothing", self.label_smoothing, lo=0.0, hi=1.0)
        check_value("val_conf", self.val_conf, lo=0.0, hi=1.0)
        check_value("val_iou", self.val_iou, lo=0.0, hi=1.0)
        check_device("device", self.device)
