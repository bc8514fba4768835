"""SGD with YOLOv5's three parameter groups, its learning-rate schedule and warmup.

Groups: 0 = biases (no weight decay; a higher learning rate during warmup), 1 = convolution and
linear weights (weight decay), 2 = normalisation-layer weights (no weight decay). Only trainable
parameters are included, so frozen layers are untouched by the optimiser.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import torch
from torch import nn

from wtkit.training.hyp import Hyp

NOMINAL_BATCH = 64
"""Gradients are accumulated until about this many images contribute to one step."""

BIAS_GROUP = 0


def accumulate_steps(batch_size: int) -> int:
    """Batches per optimiser step after warmup: ``max(round(64 / batch_size), 1)``."""
    return max(round(NOMINAL_BATCH / batch_size), 1)


def build_optimizer(model: nn.Module, hyp: Hyp, batch_size: int, optimizer: str = "SGD") -> torch.optim.Optimizer:
    """The optimiser over ``model``'s trainable parameters in three groups.

    Args:
        model: the (unwrapped) model.
        hyp: ``lr0``, ``momentum`` and ``weight_decay`` are used.
        batch_size: total images per batch over all processes; weight decay is scaled by
            ``batch_size · accumulate / 64``.
        optimizer: ``SGD`` (nesterov), ``Adam`` or ``AdamW`` (betas = (momentum, 0.999)).
    """
    decay = hyp.weight_decay * batch_size * accumulate_steps(batch_size) / NOMINAL_BATCH
    biases: list[nn.Parameter] = []
    weights: list[nn.Parameter] = []
    norms: list[nn.Parameter] = []
    seen: set[int] = set()
    for module in model.modules():
        for name, p in module.named_parameters(recurse=False):
            if not p.requires_grad or id(p) in seen:
                continue
            seen.add(id(p))
            if name == "bias":
                biases.append(p)
            elif isinstance(module, nn.modules.batchnorm._NormBase | nn.GroupNorm | nn.LayerNorm):
                norms.append(p)
            else:
                weights.append(p)
    groups = [
        {"params": biases, "weight_decay": 0.0, "name": "bias"},
        {"params": weights, "weight_decay": decay, "name": "weight"},
        {"params": norms, "weight_decay": 0.0, "name": "norm"},
    ]
    if optimizer == "SGD":
        return torch.optim.SGD(groups, lr=hyp.lr0, momentum=hyp.momentum, nesterov=True)
    if optimizer == "Adam":
        return torch.optim.Adam(groups, lr=hyp.lr0, betas=(hyp.momentum, 0.999))
    if optimizer == "AdamW":
        return torch.optim.AdamW(groups, lr=hyp.lr0, betas=(hyp.momentum, 0.999))
    raise ValueError(f"unknown optimizer {optimizer!r}")


def lr_lambda(epochs: int, lrf: float, cos: bool = False) -> Callable[[int], float]:
    """Epoch → learning-rate factor: linear from 1 to ``lrf`` over ``epochs`` (or one-cycle cosine)."""
    if cos:
        return lambda e: ((1 - math.cos(e * math.pi / epochs)) / 2) * (lrf - 1) + 1
    return lambda e: (1 - e / epochs) * (1.0 - lrf) + lrf


def warmup_iterations(hyp: Hyp, batches_per_epoch: int) -> int:
    """Warmup length in batches: ``warmup_epochs`` epochs, but at least 100 batches (0 = none)."""
    if hyp.warmup_epochs <= 0:
        return 0
    return max(round(hyp.warmup_epochs * batches_per_epoch), 100)


def apply_warmup(
    optimizer: torch.optim.Optimizer, hyp: Hyp, ni: int, nw: int, epoch_factor: float, batch_size: int
) -> int:
    """Set the groups' learning rates and momentum for batch ``ni`` of a warmup of ``nw`` batches.

    The bias group's rate falls from ``warmup_bias_lr`` while the others rise from 0, all reaching
    ``lr0 · epoch_factor`` at ``nw``; momentum rises from ``warmup_momentum`` to ``momentum``.

    Returns:
        The number of batches to accumulate per optimiser step at this point (1 → 64/batch_size).
    """
    xi = [0, nw]
    for j, group in enumerate(optimizer.param_groups):
        start = hyp.warmup_bias_lr if j == BIAS_GROUP else 0.0
        group["lr"] = float(np.interp(ni, xi, [start, group["initial_lr"] * epoch_factor]))
        momentum = float(np.interp(ni, xi, [hyp.warmup_momentum, hyp.momentum]))
        if "momentum" in group:
            group["momentum"] = momentum
        elif "betas" in group:
            group["betas"] = (momentum, group["betas"][1])
    return max(1, round(float(np.interp(ni, xi, [1, NOMINAL_BATCH / batch_size]))))
