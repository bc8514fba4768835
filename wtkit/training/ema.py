"""Exponential moving average of a model's weights (what validation and ``best.pt`` use)."""

from __future__ import annotations

import copy
import math

import torch
from torch import nn


def unwrap(model: nn.Module) -> nn.Module:
    """The underlying module of a ``DistributedDataParallel``/``DataParallel`` wrapper."""
    return model.module if isinstance(model, (nn.parallel.DistributedDataParallel, nn.DataParallel)) else model


class ModelEMA:
    """EMA over every floating state_dict entry (parameters and BatchNorm buffers).

    After ``updates`` optimiser steps the decay is ``decay · (1 − exp(−updates / tau))``, so early
    averages follow the model closely. Entries listed in ``skip`` (frozen layers, which never
    change) are left untouched rather than averaged, so they stay bit-identical to the model's (an average of
    equal values is not always bit-equal in floating point).

    Args:
        model: the model being trained (a DDP wrapper is unwrapped).
        decay: the asymptotic decay.
        tau: ramp-up length in updates.
        updates: updates already done (when resuming).
        skip: state_dict keys never to average.
    """

    def __init__(
        self,
        model: nn.Module,
        decay: float = 0.9999,
        tau: float = 2000.0,
        updates: int = 0,
        skip: frozenset[str] = frozenset(),
    ) -> None:
        self.ema = copy.deepcopy(unwrap(model)).eval()
        for p in self.ema.parameters():
            p.requires_grad_(False)
        self.updates = updates
        self.decay_max, self.tau = decay, tau
        self.skip = skip

    def decay(self) -> float:
        """The decay the next update will use."""
        return self.decay_max * (1 - math.exp(-self.updates / self.tau))

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        """Blend the model's current state into the average (call after each optimiser step)."""
        self.updates += 1
        d = self.decay()
        msd = unwrap(model).state_dict()
        for k, v in self.ema.state_dict().items():
            if not v.dtype.is_floating_point or k in self.skip:
                continue
            v.mul_(d).add_(msd[k].detach(), alpha=1 - d)

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The averaged weights (a state_dict with the model's keys)."""
        return self.ema.state_dict()
