"""The detector training recipe (YOLOv5's): data, augmentation, hyperparameters, loss, optimiser,
EMA, validation and the trainer. The inference library it trains for is :mod:`wtkit.detect`.

Attributes are imported lazily (PEP 562), so ``import wtkit.training`` does not import torch.

Public API:
    train, TrainConfig: ``train(TrainConfig(data="data.yaml", ...))`` runs ``wtkit train-detector``.
    TrainProgress, TrainResult, NonFiniteLossError: :mod:`wtkit.training.engine`.

Modules:
    config: :class:`TrainConfig` and its checks.
    setup: processes and seeds, model building, the data scan, the run folder, resume.
    engine: the epoch loop (:func:`train`).
    dataset, augment: the training :class:`~wtkit.training.dataset.YoloDataset` and its augmentations.
    hyp (with ``hyp_scratch_low.yaml``), loss, optim, ema: YOLOv5's hyperparameters, loss,
        optimiser and schedule, and weight averaging.
    validate: the per-epoch validation (``val.py``'s settings and rect batches).
"""

from __future__ import annotations

from wtkit.lazy import lazy_exports

_EXPORTS: dict[str, str] = {
    "train": "wtkit.training.engine",
    "TrainConfig": "wtkit.training.config",
    "TrainProgress": "wtkit.training.engine",
    "TrainResult": "wtkit.training.engine",
    "NonFiniteLossError": "wtkit.training.engine",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
