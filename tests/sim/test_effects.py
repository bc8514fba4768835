"""Sensor effects: each effect runs only when its draw says so, deterministically per seed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from wtkit.sim.config import load_scene_config
from wtkit.sim.effects import SensorEffects

PROBS = ("motion_blur_prob", "defocus_prob", "colour_jitter_prob", "iso_noise_prob", "gauss_noise_prob", "jpeg_prob")


def _effects(**probs: float) -> SensorEffects:
    base = load_scene_config(None).effects
    return SensorEffects(dataclasses.replace(base, **{**dict.fromkeys(PROBS, 0.0), **probs}))


@pytest.fixture(scope="module")
def image() -> np.ndarray:
    return (np.random.default_rng(0).random((48, 64, 3)) * 255).astype(np.uint8)


@pytest.mark.parametrize("name", PROBS)
def test_each_effect_changes_the_image_and_is_seeded(image, name) -> None:
    fx = _effects(**{name: 1.0})
    a, b, c = fx(image, 5), fx(image, 5), fx(image, 6)
    assert a.shape == image.shape and a.dtype == np.uint8
    assert not np.array_equal(a, image)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_no_effect_drawn_returns_the_image(image) -> None:
    assert np.array_equal(_effects()(image, 3), image)


def test_effects_fire_at_their_probability(image) -> None:
    fx = _effects(jpeg_prob=0.3)
    changed = sum(not np.array_equal(fx(image, s), image) for s in range(300))
    assert 60 <= changed <= 120  # binomial(300, 0.3): mean 90, sd 7.9
