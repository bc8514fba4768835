"""Post-processing: depth-based haze (numpy/OpenCV) and albumentations sensor effects."""

from __future__ import annotations

import numpy as np

from wtkit.sim.config import EffectsConfig


def apply_haze(rgb: np.ndarray, depth: np.ndarray, mask: np.ndarray, beta: float, air: np.ndarray) -> None:
    """Blend pixels under ``mask`` towards the air-light ``air`` by ``1 - exp(-beta * depth)``, in place.

    Only the masked pixels are touched (turbines usually cover a small part of the image).

    Args:
        rgb: (H, W, 3) uint8 C-contiguous image, modified in place.
        depth: (H, W) float32 planar depth (m).
        mask: (H, W) bool pixels to haze.
        beta: extinction coefficient (1/m).
        air: (3,) float32 air-light colour (0-255).
    """
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return
    t = np.exp(depth.reshape(-1)[idx] * np.float32(-beta))[:, None]
    flat = rgb.reshape(-1, 3)
    px = flat[idx].astype(np.float32)
    flat[idx] = (air + (px - air) * t + np.float32(0.5)).clip(0, 255).astype(np.uint8)


def _import_albumentations():
    """Import albumentations without its PyPI update check and without pulling in torch.

    albumentations imports ``albumentations.pytorch`` (hence torch, ~450 MB and ~1.5 s) when
    torch is importable; the scene needs none of it. When torch is not loaded yet, the import is
    made to fail for that one statement only, then torch is importable again as usual.
    """
    import os
    import sys

    os.environ.setdefault("NO_ALBUMENTATIONS_UPDATE", "1")
    if "albumentations" in sys.modules or "torch" in sys.modules:
        import albumentations

        return albumentations
    sys.modules["torch"] = None  # type: ignore[assignment]
    try:
        import albumentations
    finally:
        if sys.modules.get("torch", 0) is None:
            del sys.modules["torch"]
    return albumentations


def build_effects(cfg: EffectsConfig):  # -> albumentations.Compose | None
    """A fresh albumentations Compose of the configured sensor effects (one per Simulator)."""
    if not cfg.enabled:
        return None
    A = _import_albumentations()

    def odd(v: int) -> int:
        return v if v % 2 == 1 else v + 1

    transforms = [
        A.MotionBlur(
            blur_limit=(odd(cfg.motion_blur_px[0]), odd(cfg.motion_blur_px[1])), p=cfg.motion_blur_prob
        ),
        A.Defocus(radius=cfg.defocus_radius_px, alias_blur=(0.1, 0.3), p=cfg.defocus_prob),
        A.ColorJitter(
            brightness=cfg.brightness,
            contrast=cfg.contrast,
            saturation=cfg.saturation,
            hue=cfg.hue,
            p=cfg.colour_jitter_prob,
        ),
        A.ISONoise(color_shift=(0.01, 0.03), intensity=cfg.iso_noise_intensity, p=cfg.iso_noise_prob),
        A.GaussNoise(std_range=cfg.gauss_noise_std, noise_scale_factor=0.5, p=cfg.gauss_noise_prob),
        A.ImageCompression(compression_type="jpeg", quality_range=cfg.jpeg_quality, p=cfg.jpeg_prob),
    ]
    return A.Compose(transforms, seed=0)


def apply_effects(compose, rgb: np.ndarray, seed: int) -> np.ndarray:
    """Run ``compose`` on ``rgb`` re-seeded with ``seed`` (deterministic); identity for ``None``."""
    if compose is None:
        return rgb
    compose.set_random_seed(int(seed))
    return compose(image=rgb)["image"]
