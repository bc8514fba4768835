"""Deterministic train/val/test assignment with exact proportions.

The split of image ``index`` depends only on the global seed, the total number of images ``N`` and
the split fractions: the counts are ``N · fraction`` rounded by the largest-remainder method (so
they sum to ``N`` and each is within one image of its exact share), and a permutation of
``0..N-1`` drawn from ``numpy.random.default_rng([seed, N, SPLIT_STREAM])`` hands the first
``n_train`` positions to ``train``, the next ``n_val`` to ``val`` and the rest to ``test``.
Workers, shards and resumed runs therefore all agree on every image's split.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

SPLIT_NAMES: tuple[str, str, str] = ("train", "val", "test")

SPLIT_STREAM = 0x5D117
"""Third seed word of the split permutation's generator (keeps it apart from per-image streams)."""


def split_counts(num_images: int, fractions: Sequence[float]) -> tuple[int, ...]:
    """Images per split: ``num_images · fractions`` rounded by largest remainder (ties: earlier split).

    Args:
        num_images: total number of images, >= 0.
        fractions: non-negative fractions summing to 1 (one per split).
    """
    exact = [num_images * f for f in fractions]
    counts = [int(np.floor(e)) for e in exact]
    remainders = [e - c for e, c in zip(exact, counts, strict=True)]
    order = sorted(range(len(fractions)), key=lambda i: (-remainders[i], i))
    for i in order[: num_images - sum(counts)]:
        counts[i] += 1
    return tuple(counts)


def assign_splits(seed: int, num_images: int, fractions: Sequence[float]) -> np.ndarray:
    """Split index (0 = train, 1 = val, 2 = test) of every image, shape (num_images,) int8."""
    counts = split_counts(num_images, fractions)
    perm = np.random.default_rng([seed, num_images, SPLIT_STREAM]).permutation(num_images)
    out = np.empty(num_images, np.int8)
    start = 0
    for split, n in enumerate(counts):
        out[perm[start : start + n]] = split
        start += n
    return out
