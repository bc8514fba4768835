"""Post-processing: depth-based haze (numpy/OpenCV) and the sensor effects (albumentations + a grain bank)."""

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
    haze_pixels(rgb, idx, depth.reshape(-1)[idx], beta, air)


def haze_pixels(
    rgb: np.ndarray,
    idx: np.ndarray,
    depth: np.ndarray,
    beta: float,
    air: np.ndarray,
    colour: np.ndarray | None = None,
) -> None:
    """:func:`apply_haze` for the flat pixel indices ``idx`` whose depths (m) are ``depth``, in place.

    Args:
        colour: (K, 3) unhazed colours of those pixels; default: their current colour in ``rgb``.
    """
    if idx.size == 0:
        return
    t = np.exp(depth.astype(np.float32, copy=False) * np.float32(-beta))[:, None]
    flat = rgb.reshape(-1, 3)
    px = (flat[idx] if colour is None else colour).astype(np.float32)
    flat[idx] = (air + (px - air) * t + np.float32(0.5)).clip(0, 255).astype(np.uint8)


def import_albumentations():
    """Import albumentations without its PyPI update check and without pulling in torch.

    The one place that sets ``NO_ALBUMENTATIONS_UPDATE`` (no network request at import).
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


NOISE_BANK_SEED = 11
NOISE_UNIT = 24.0  # one standard deviation of the stored grain (uint8 counts around 128)


class SensorEffects:
    """The configured sensor effects, deterministic per image seed.

    albumentations applies motion blur, defocus, colour jitter and ISO noise, then a Gaussian grain
    is added from a bank precomputed once (a random window of it per image: a fresh 640x480 normal
    draw costs ~7 ms, the window ~0.3 ms), then, with ``auto_exposure_prob``, the camera's automatic
    exposure and tone curve (:func:`auto_expose`), then albumentations' JPEG round trip.

    Args:
        cfg: effect probabilities and strengths.
    """

    def __init__(self, cfg: EffectsConfig) -> None:
        A = import_albumentations()

        def odd(v: int) -> int:
            return v if v % 2 == 1 else v + 1

        self.cfg = cfg
        self._before = A.Compose(
            [
                A.MotionBlur(
                    blur_limit=(odd(cfg.motion_blur_px[0]), odd(cfg.motion_blur_px[1])),
                    p=cfg.motion_blur_prob,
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
            ],
            seed=0,
        )
        self._after = A.Compose(
            [A.ImageCompression(compression_type="jpeg", quality_range=cfg.jpeg_quality, p=cfg.jpeg_prob)],
            seed=0,
        )
        self._grain: dict[tuple[int, int], np.ndarray] = {}

    def _bank(self, h: int, w: int) -> np.ndarray:
        """(h + 64, w + 64, 3) uint8 grain, 2-pixel correlated, mean 128, std ``NOISE_UNIT`` (per size)."""
        bank = self._grain.get((h, w))
        if bank is None:
            import cv2

            rng = np.random.default_rng(NOISE_BANK_SEED)
            hh, ww = (h + 64) // 2 + 1, (w + 64) // 2 + 1
            half = rng.normal(0.0, 1.0, (hh, ww, 3)).astype(np.float32)
            full = cv2.resize(half, (2 * ww, 2 * hh), interpolation=cv2.INTER_LINEAR)[: h + 64, : w + 64]
            full *= np.float32(NOISE_UNIT / max(float(full.std()), 1e-6))
            bank = np.clip(full + 128.0, 0, 255).astype(np.uint8)
            self._grain[(h, w)] = bank
        return bank

    def __call__(self, rgb: np.ndarray, seed: int) -> np.ndarray:
        """Apply the effects to an (H, W, 3) uint8 RGB image; same ``seed`` → same bytes."""
        seed = int(seed)
        self._before.set_random_seed(seed)
        out = self._before(image=rgb)["image"]
        cfg = self.cfg
        rng = np.random.default_rng([seed, 1])
        if rng.random() < cfg.gauss_noise_prob:
            import cv2

            h, w = out.shape[:2]
            bank = self._bank(h, w)
            oy, ox = (int(v) for v in rng.integers(0, 65, 2))
            k = float(rng.uniform(*cfg.gauss_noise_std)) * 255.0 / NOISE_UNIT
            grain = bank[oy : oy + h, ox : ox + w]
            out = cv2.addWeighted(np.ascontiguousarray(out), 1.0, grain, k, -128.0 * k)
        if cfg.auto_exposure_prob > 0.0:  # its own stream: scenes without it keep their bytes
            rng_e = np.random.default_rng([seed, 2])
            if rng_e.random() < cfg.auto_exposure_prob:
                target = float(rng_e.uniform(*cfg.exposure_target))
                out = auto_expose(np.ascontiguousarray(out), target, float(rng_e.uniform(*cfg.tone_contrast)))
        self._after.set_random_seed(seed)
        return self._after(image=out)["image"]


def exposure_curve(rgb: np.ndarray, target: float, contrast: float = 1.0, iterations: int = 4) -> np.ndarray:
    """The (256,) uint8 tone curve that gives ``rgb`` a mean luminance of ``target`` (0-1).

    The curve is a gain (the exposure) followed by a contrast of ``contrast`` about the target
    luminance, clipped to 0-255. The gain is solved on the luminance histogram of every fourth pixel
    in each direction: first ``target / mean``, then corrected ``iterations`` times for the clipping.

    Args:
        rgb: (H, W, 3) uint8 RGB image.
        target: mean luminance wanted (fraction of 255).
        contrast: slope of the curve about the target (1 = exposure only).
    """
    import cv2

    grey = cv2.cvtColor(np.ascontiguousarray(rgb[::4, ::4]), cv2.COLOR_RGB2GRAY)
    hist = np.bincount(grey.ravel(), minlength=256).astype(np.float64)
    hist /= max(hist.sum(), 1.0)
    v = np.arange(256, dtype=np.float64)
    t = target * 255.0
    gain = t / max(float(hist @ v), 1.0)
    for _ in range(iterations):
        mean = float(hist @ np.clip(t + contrast * (gain * v - t), 0.0, 255.0))
        gain *= t / max(mean, 1e-3)
    return np.clip(t + contrast * (gain * v - t) + 0.5, 0.0, 255.0).astype(np.uint8)


def auto_expose(rgb: np.ndarray, target: float, contrast: float = 1.0) -> np.ndarray:
    """``rgb`` (uint8 RGB) through :func:`exposure_curve`: a camera's automatic exposure and tone curve.

    UAV photographs come out of the camera's automatic exposure in a narrow band of mean luminance
    (0.37-0.45 for the WTA photographs, ``docs/real/domain_gap.json``) with a steeper tone curve than
    a render's; this maps a render there. The same curve is applied to each channel (hue kept up to
    clipping).
    """
    import cv2

    return cv2.LUT(rgb, exposure_curve(rgb, target, contrast))


def build_effects(cfg: EffectsConfig) -> SensorEffects | None:
    """The sensor effects of ``cfg`` (one per Simulator), ``None`` when disabled."""
    return SensorEffects(cfg) if cfg.enabled else None


def apply_effects(effects: SensorEffects | None, rgb: np.ndarray, seed: int) -> np.ndarray:
    """Run ``effects`` on ``rgb`` with ``seed`` (deterministic); identity for ``None``."""
    return rgb if effects is None else effects(rgb, seed)
