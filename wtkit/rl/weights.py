"""The detector of yolo perception: the shipped default weights and the classes perception reads.

Yolo perception (the default of the environment and of ``wtkit train-policy``) runs a detector on
the drone's camera images. Without ``weights`` it uses :data:`SHIPPED_DETECTOR`, the detector that
comes with wtkit, looked up from the current folder. The perception reads the detector's ``rotor``
boxes (the target) and its ``blade`` boxes (where the leading edge is sought), so a detector
without both classes is refused. Importing this module is cheap (torch is imported by
:func:`check_detector` only).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from wtkit.errors import ConfigError

SHIPPED_DETECTOR = "weights/wtkit-yolov5s-turbine.pt"
"""yolo perception's weights when none are given (relative to the current folder)."""
PERCEPTION_CLASSES = ("rotor", "blade")
"""The detector classes yolo perception reads."""


def detector_weights(weights: str | os.PathLike | None, hint: str = "--weights PATH") -> str:
    """``weights``, or the shipped detector when None (one line naming the file when it is missing).

    Args:
        weights: the detector checkpoint asked for, or None.
        hint: how the caller passes weights (named in the error).
    """
    if weights is not None:
        return os.fspath(weights)
    if not Path(SHIPPED_DETECTOR).is_file():
        raise ConfigError(
            f"weights: {SHIPPED_DETECTOR} not found (the shipped detector that yolo perception uses by default, "
            f"looked up from the current folder {Path.cwd()}); run from the wtkit folder, pass the detector "
            f"with {hint}, or use oracle perception"
        )
    return SHIPPED_DETECTOR


def check_classes(names: Iterable[object] | None, weights: str | os.PathLike) -> None:
    """Refuse a detector whose class names lack ``rotor`` or ``blade`` (naming the file and its classes)."""
    have = [str(n) for n in (names or ())]
    missing = [n for n in PERCEPTION_CLASSES if n not in have]
    if missing:
        raise ConfigError(
            f"weights: {os.fspath(weights)}: classes {have} have no {' and no '.join(missing)} "
            "(yolo perception reads rotor and blade boxes: a detector trained on wtkit data, classes rotor, "
            "blade, tower)"
        )


def check_detector(weights: str | os.PathLike) -> None:
    """Read a detector checkpoint safely and refuse it unless it has the classes yolo perception reads.

    An ONNX export is not read here: the environment checks the classes of the model it opens.

    Raises:
        WeightsError: the file cannot be read safely or is not a YOLOv5 checkpoint.
        ConfigError: a class of :data:`PERCEPTION_CLASSES` is missing.
    """
    from wtkit.detect.onnx_backend import is_onnx_path

    if is_onnx_path(weights):
        return
    from wtkit.detect.weights import load_checkpoint

    check_classes(load_checkpoint(weights)["names"], weights)


__all__ = ["PERCEPTION_CLASSES", "SHIPPED_DETECTOR", "check_classes", "check_detector", "detector_weights"]
