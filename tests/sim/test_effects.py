"""Sensor effects: each effect runs only when its draw says so, deterministically per seed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from wtkit.sim.config import load_scene_config
from wtkit.sim.effects import SensorEffects, auto_expose

PROBS = (
    "motion_blur_prob", "defocus_prob", "colour_jitter_prob", "iso_noise_prob", "gauss_noise_prob", "jpeg_prob",
    "auto_exposure_prob",
)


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


def _luminance(rgb: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float64) / 255.0


@pytest.mark.parametrize("scale", [0.3, 0.6, 1.0])
@pytest.mark.parametrize("contrast", [1.0, 1.8])
def test_auto_exposure_reaches_its_target_luminance(scale, contrast) -> None:
    rng = np.random.default_rng(1)
    sky = np.linspace(150, 250, 120)[:, None, None] * np.ones((120, 160, 3))
    ground = rng.uniform(40, 160, (120, 160, 3))
    img = (np.concatenate([sky, ground]) * scale).clip(0, 255).astype(np.uint8)
    out = auto_expose(img, 0.41, contrast)
    assert abs(_luminance(out).mean() - 0.41) < 0.01
    assert (_luminance(out).std() > _luminance(img).std() * 0.41 / _luminance(img).mean() * 1.3) == (contrast > 1)


def test_auto_exposure_draws_its_target_from_the_config(image) -> None:
    fx = _effects(auto_exposure_prob=1.0)
    lo, hi = fx.cfg.exposure_target
    means = [_luminance(fx(image, s)).mean() for s in range(20)]
    assert lo - 0.02 < min(means) and max(means) < hi + 0.02  # gain solved on 1/16 of the 48x64 pixels
    assert max(means) - min(means) > 0.3 * (hi - lo)


@pytest.mark.parametrize(
    ("override", "field"),
    [({"effects.exposure_target": [0.5, 1.2]}, "effects.exposure_target"),
     ({"effects.tone_contrast": [2.0, 1.0]}, "effects.tone_contrast"),
     ({"effects.auto_exposure_prob": 1.5}, "effects.auto_exposure_prob"),
     ({"environment.dry_land": [0.0, 2.0]}, "environment.dry_land")],
)
def test_bad_exposure_and_dry_land_settings_name_their_field(override, field) -> None:
    from wtkit.errors import ConfigError

    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        load_scene_config(None, override)
