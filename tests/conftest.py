"""Shared test helpers: the repository root and small YOLOv5 models whose outputs depend on the image.

The test packages mirror ``wtkit/`` (``tests/detect/`` tests ``wtkit.detect``, ...); the CLI
checks every package's tests use live in ``tests/cli_checks.py`` (importable: ``pythonpath``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def calibrated_yolo(size: str, nc: int, names: Sequence[str], head_scale: float) -> Any:
    """A seeded random YOLOv5 whose BatchNorm statistics come from one batch, so its outputs depend on
    the image; the head's weights are scaled by ``head_scale`` to spread the confidences over (0, 1)."""
    import torch

    from wtkit.detect.model import YOLOv5

    torch.manual_seed(0)
    model = YOLOv5(size, nc=nc, names=list(names)).calibrate_batchnorm(torch.rand(2, 3, 96, 96))
    with torch.no_grad():
        for conv in model.detect.m:
            conv.weight.mul_(head_scale)
    return model


@pytest.fixture(scope="session")
def make_calibrated_yolo() -> Callable[..., Any]:
    """:func:`calibrated_yolo` as a fixture (``make_calibrated_yolo("n", 2, ["rotor", "blade"], 0.2)``)."""
    return calibrated_yolo


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT
