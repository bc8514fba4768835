"""Fine ground detail: scrub, rocks and bare soil at full resolution, anchored to the ground.

The land textures of :mod:`wtkit.sim.background` are fields and woods of 3 m texels, and the
background is computed at a quarter of the image resolution: the ground of a render is smooth
where a UAV photograph of a wind farm shows bushes, stones and tracks down to the pixel (the
photographs' Laplacian variance is about 17 times the renders', ``docs/real-photos.md``). This
layer multiplies the land pixels by a detail pattern sampled at two scales (0.35 m and 1.6 m per
texel) in ground coordinates, so it moves with the ground under a moving camera and shrinks with
distance; each scale fades out where a pixel covers more ground than two of its texels, and the
haze fades all of it. Turbines are composited afterwards and keep their pixels.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from wtkit.sim.background import GROUND_N, fractal_noise, ground_hits, wrap_coords
from wtkit.sim.camera import CameraParams

DETAIL_M_PER_PX = (0.35, 1.6)  # fine and coarse octave
DETAIL_VARIANTS = 4


@functools.lru_cache(maxsize=DETAIL_VARIANTS)
def detail_texture(variant: int) -> np.ndarray:
    """(GROUND_N, GROUND_N) float32 periodic pattern ``variant``: dark bushes (< 0) on brighter soil (> 0)."""
    rng = np.random.default_rng([variant, 11])
    bushes = fractal_noise(rng, (GROUND_N, GROUND_N), beta=rng.uniform(1.1, 1.5))
    cover = float(rng.uniform(0.35, 0.65))
    mask = np.clip((bushes - np.quantile(bushes, 1.0 - cover)) * 9.0, 0.0, 1.0)
    grain = fractal_noise(rng, (GROUND_N, GROUND_N), beta=0.6)
    pattern = -0.6 * mask + (1.0 - mask) * (0.25 + 0.2 * grain) + mask * 0.12 * grain
    return (pattern - pattern.mean()).astype(np.float32)


def apply_ground_detail(
    rgb: np.ndarray, cam: CameraParams, ground: object, strength: float, beta_per_m: float
) -> None:
    """Multiply the land pixels of ``rgb`` (H, W, 3 uint8, the background before the turbines) by the detail.

    Args:
        rgb: the full-resolution background, changed in place.
        cam: its camera.
        ground: the :class:`~wtkit.sim.params.GroundParams` (its offset and rotation anchor the detail).
        strength: contrast of the detail (0 leaves the image unchanged).
        beta_per_m: haze extinction coefficient (the detail fades like the ground's colour).
    """
    if strength <= 0 or ground.offshore:
        return
    h, w = rgb.shape[:2]
    # ground coordinates and octave weights at half resolution (smooth maps), interpolated to full
    dx, dy, dz, _ = cam.ray_components(2)
    below = dz < -1e-6
    rows = np.flatnonzero(below.any(axis=1))
    if rows.size == 0:
        return
    r0, r1 = int(rows[0]), int(rows[-1]) + 1
    dx, dy, dz, below = dx[r0:r1], dy[r0:r1], dz[r0:r1], below[r0:r1]
    neg, n2, dist, gx, gy = ground_hits(cam, ground, dx, dy, dz)
    footprint = np.maximum(dist * np.sqrt(n2) / (np.float32(cam.focal_px() / 2) * neg) / np.float32(2.0),
                           np.float32(1e-6))  # metres of ground per full-resolution pixel
    keep = np.float32(strength) * np.exp(-np.float32(beta_per_m) * dist) * below
    y0, y1 = min(2 * r0, h), min(2 * r1, h)
    size = (w, y1 - y0)

    def full(a: np.ndarray) -> np.ndarray:
        return cv2.resize(a, (a.shape[1] * 2, a.shape[0] * 2), interpolation=cv2.INTER_LINEAR)[: size[1], : size[0]]

    gx, gy = full(gx), full(gy)
    tex = detail_texture(ground.index % DETAIL_VARIANTS)
    factor = np.ones((size[1], size[0]), np.float32)
    for k, m in enumerate(DETAIL_M_PER_PX):
        m = np.float32(m)
        weight = full(keep * np.clip(np.float32(2.0) * m / footprint, 0.0, 1.0))
        octave = cv2.remap(tex, wrap_coords(gx / m + np.float32(97.0 * k), GROUND_N),
                           wrap_coords(gy / m + np.float32(53.0 * k), GROUND_N), cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_WRAP)
        factor += octave * weight
    region = rgb[y0:y1]
    region[:] = cv2.convertScaleAbs(cv2.multiply(region, cv2.merge([factor, factor, factor]), dtype=cv2.CV_32F))
