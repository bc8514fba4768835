"""Sky and ground: procedural texture banks (built once) and the per-image background image.

The sky is an equirectangular panorama (azimuth x elevation 0-90 degrees) looked up per pixel
ray. The ground (land or sea) is the plane z=0, textured by intersecting each pixel ray with it
and hazed by its distance, so the background needs no pybullet geometry and carries exact
planar depth. Everything is numpy/OpenCV and deterministic given the bank seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from wtkit.sim.camera import CameraParams

SKY_W, SKY_H = 512, 160  # panorama: 360 degrees x (0..90 degrees elevation, row 0 = zenith)
GROUND_N = 512  # ground texture size (pixels, periodic)
LAND_M_PER_PX = 3.0
SEA_M_PER_PX = 0.6


def fractal_noise(
    rng: np.random.Generator, shape: tuple[int, int], beta: float = 2.0, anisotropy: float = 1.0
) -> np.ndarray:
    """Periodic 1/f^beta noise in [-1, 1] (float32), optionally stretched along x by ``anisotropy``."""
    h, w = shape
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None, :] * anisotropy
    f = np.sqrt(fx**2 + fy**2)
    f[0, 0] = 1.0
    spec = (rng.normal(size=f.shape) + 1j * rng.normal(size=f.shape)) / f ** (beta / 2)
    spec[0, 0] = 0.0
    img = np.fft.irfft2(spec, s=shape)
    img /= max(np.abs(img).max(), 1e-9)
    return img.astype(np.float32)


def wrap_coords(x: np.ndarray, n: float) -> np.ndarray:
    """``x`` modulo ``n`` for float32 texture coordinates (``np.mod`` is ~30x slower on float32).

    The result lies in [0, n]; ``n`` itself wraps to texel 0 under ``cv2.BORDER_WRAP``.
    """
    n = np.float32(n)
    return x - np.floor(x * (np.float32(1.0) / n)) * n


def _mix(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    return a + (b - a) * t[..., None]


def _sky_panorama(rng: np.random.Generator, kind: str) -> np.ndarray:
    """One (SKY_H, SKY_W, 3) uint8 RGB panorama; for dusk the glow is centred at azimuth 0 (column 0)."""
    el = np.linspace(90.0, 0.0, SKY_H, dtype=np.float32)[:, None] * np.ones((1, SKY_W), np.float32)
    az = np.linspace(0.0, 2 * np.pi, SKY_W, endpoint=False, dtype=np.float32)[None, :] * np.ones((SKY_H, 1))
    up = 1.0 - np.exp(-el / rng.uniform(8.0, 20.0))
    if kind in ("clear", "cloudy"):
        zen = np.array([rng.uniform(60, 100), rng.uniform(110, 145), rng.uniform(170, 210)])
        hor = np.array([rng.uniform(180, 215), rng.uniform(198, 225), rng.uniform(215, 238)])
        img = _mix(np.broadcast_to(hor, (SKY_H, SKY_W, 3)), np.broadcast_to(zen, (SKY_H, SKY_W, 3)), up)
    elif kind == "overcast":
        g = rng.uniform(150, 215)
        hor = np.array([g, g, g + rng.uniform(0, 8)]) * rng.uniform(0.97, 1.0, 3)
        zen = hor * rng.uniform(0.85, 1.0)
        img = _mix(np.broadcast_to(hor, (SKY_H, SKY_W, 3)), np.broadcast_to(zen, (SKY_H, SKY_W, 3)), up)
        n = cv2.resize(fractal_noise(rng, (128, 256), 2.4), (SKY_W, SKY_H))
        img = img * (1.0 + 0.07 * n[..., None])
    else:  # dusk
        glow = np.exp(-((np.angle(np.exp(1j * az)) / rng.uniform(0.6, 1.2)) ** 2)).astype(np.float32)
        low = np.exp(-el / rng.uniform(6.0, 14.0))
        warm = np.array([rng.uniform(225, 250), rng.uniform(120, 165), rng.uniform(60, 110)])
        pale = np.array([rng.uniform(150, 190), rng.uniform(140, 170), rng.uniform(150, 185)])
        zen = np.array([rng.uniform(40, 80), rng.uniform(55, 90), rng.uniform(110, 160)])
        hor = _mix(np.broadcast_to(pale, (SKY_H, SKY_W, 3)), np.broadcast_to(warm, (SKY_H, SKY_W, 3)), glow)
        img = _mix(np.broadcast_to(zen, (SKY_H, SKY_W, 3)), hor, low)
    if kind in ("cloudy", "dusk", "overcast"):
        img = _add_clouds(rng, img, el, az, kind)
    return np.clip(img, 0, 255).astype(np.uint8)


def _add_clouds(
    rng: np.random.Generator, img: np.ndarray, el: np.ndarray, az: np.ndarray, kind: str
) -> np.ndarray:
    """Cumulus-like clouds on a horizontal layer, seen in perspective (compressed near the horizon)."""
    tex = fractal_noise(rng, (512, 512), beta=rng.uniform(2.2, 3.0))
    cover = {"cloudy": rng.uniform(0.25, 0.6), "dusk": rng.uniform(0.1, 0.4), "overcast": 0.2}[kind]
    r = 1.0 / np.tan(np.radians(np.maximum(el, 1.0)))  # distance on the cloud layer in layer heights
    scale = rng.uniform(40.0, 90.0)
    mx = np.mod(r * np.cos(az) * scale, 512).astype(np.float32)
    my = np.mod(r * np.sin(az) * scale, 512).astype(np.float32)
    n = cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    thr = np.quantile(tex, 1.0 - cover)
    dens = np.clip((n - thr) / 0.25, 0.0, 1.0) * np.clip(el / 3.0, 0.0, 1.0)
    shade = np.clip(0.5 + 0.5 * (n - thr) / 0.4, 0.0, 1.0)  # thicker = darker base
    if kind == "dusk":
        lit = np.array([235, 165, 130]) * (1.0 - 0.35 * shade[..., None])
    elif kind == "overcast":
        lit = img * (0.85 - 0.1 * shade[..., None])
    else:
        lit = np.array([250, 250, 252]) * (1.0 - 0.3 * shade[..., None])
    # far clouds fade into the horizon colour
    return img + (lit - img) * (dens * (1.0 - np.exp(-el / 4.0)))[..., None]


def _land_texture(rng: np.random.Generator) -> np.ndarray:
    """(GROUND_N, GROUND_N, 3) uint8 patchwork of fields, meadows and woods (periodic)."""
    n = GROUND_N
    k = int(rng.integers(40, 90))
    seeds = rng.uniform(0, n, (k, 2))
    palette = np.array(
        [
            [88, 112, 52],
            [104, 128, 60],
            [122, 138, 70],
            [140, 136, 84],
            [158, 146, 96],
            [70, 92, 44],
            [52, 72, 38],
            [118, 104, 74],
            [132, 150, 78],
        ],
        dtype=np.float32,
    )
    cols = palette[rng.integers(len(palette), size=k)] * rng.uniform(0.9, 1.1, (k, 1))
    yy, xx = np.mgrid[0:n:2, 0:n:2].astype(np.float32)
    warp = fractal_noise(rng, (n // 2, n // 2), 2.5) * 12
    best = np.full(yy.shape, np.inf, np.float32)
    label = np.zeros(yy.shape, np.int32)
    for i, (sx, sy) in enumerate(seeds):
        dx = np.abs(xx + warp - sx)
        dy = np.abs(yy - warp - sy)
        d = np.minimum(dx, n - dx) ** 2 + np.minimum(dy, n - dy) ** 2
        better = d < best
        best[better] = d[better]
        label[better] = i
    label = cv2.resize(label.astype(np.float32), (n, n), interpolation=cv2.INTER_NEAREST).astype(np.int32)
    img = cols[label]
    fine = fractal_noise(rng, (n, n), 1.6)
    img *= 1.0 + 0.12 * fine[..., None]
    woods = fractal_noise(rng, (n, n), 3.0)
    wmask = np.clip((woods - np.quantile(woods, 0.85)) * 10, 0, 1)
    img = _mix(img, np.array([45, 62, 36], np.float32) * (1 + 0.2 * fine[..., None]), wmask)
    return np.clip(img, 0, 255).astype(np.uint8)


def _sea_texture(rng: np.random.Generator) -> np.ndarray:
    """(GROUND_N, GROUND_N) float32 wave-height-like pattern in [-1, 1] (periodic, wind along x)."""
    w = fractal_noise(rng, (GROUND_N, GROUND_N), beta=rng.uniform(2.2, 2.8), anisotropy=rng.uniform(1.5, 3.0))
    return (w / max(np.abs(w).max(), 1e-6)).astype(np.float32)


@dataclass
class BackgroundBank:
    """Preloaded sky panoramas per kind and ground textures (built once per Simulator)."""

    skies: dict[str, list[np.ndarray]]
    sky_horizon: dict[str, list[np.ndarray]]
    land: list[np.ndarray]
    land_blur: list[np.ndarray]
    sea: list[np.ndarray]
    sea_colour: np.ndarray  # (K, 3) deep-water base colours
    hills: list[np.ndarray]  # (SKY_W,) elevation (degrees) of distant hills/treelines onshore

    @classmethod
    def build(cls, seed: int, size: int) -> BackgroundBank:
        """Generate ``size`` panoramas per sky kind and ``size`` land and sea textures from ``seed``."""
        from wtkit.sim.params import SKY_KINDS

        rng = np.random.default_rng([seed, 7])
        skies = {k: [_sky_panorama(rng, k) for _ in range(size)] for k in SKY_KINDS}
        horizon = {
            k: [p[-3:].reshape(-1, 3).mean(axis=0).astype(np.float32) for p in v] for k, v in skies.items()
        }
        land = [_land_texture(rng) for _ in range(size)]
        land_blur = [cv2.GaussianBlur(t, (0, 0), 6, borderType=cv2.BORDER_WRAP) for t in land]
        sea = [_sea_texture(rng) for _ in range(size)]
        sea_colour = np.stack(
            [rng.uniform(18, 45, size), rng.uniform(45, 80, size), rng.uniform(65, 100, size)], -1
        ).astype(np.float32)
        hills = []
        for _ in range(size):
            n = fractal_noise(rng, (1, SKY_W), beta=rng.uniform(1.8, 2.6))[0]
            hills.append(
                (rng.uniform(0.15, 0.5) + rng.uniform(0.3, 1.2) * (0.5 + 0.5 * n)).astype(np.float32)
            )
        return cls(skies, horizon, land, land_blur, sea, sea_colour, hills)

    def horizon_colour(self, kind: str, index: int) -> np.ndarray:
        """Mean RGB (float32, 0-255) of a panorama's horizon: the haze (air-light) colour."""
        return self.sky_horizon[kind][index % len(self.sky_horizon[kind])]


def sky_image(
    bank: BackgroundBank,
    cam: CameraParams,
    sky: object,
    scale: int,
    rays: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sky seen by ``cam`` at ``1/scale`` resolution (every pixel, also below the horizon).

    Args:
        rays: ``cam.ray_components(scale)`` when the caller has them already.

    Returns:
        ``(rgb, elevation_deg, column)``: (h, w, 3) uint8 sky, and per pixel the ray elevation
        (degrees, negative below the horizon) and the panorama column it was looked up at
        (not reduced modulo the panorama width; ``cv2.BORDER_WRAP`` wraps it).
    """
    dx, dy, dz, _ = cam.ray_components(scale) if rays is None else rays
    el = np.arcsin(dz / np.sqrt(dx * dx + dy * dy + dz * dz)) * np.float32(180 / math.pi)
    pano = bank.skies[sky.kind][sky.index % len(bank.skies[sky.kind])]
    row = (np.float32(1.0) - np.maximum(el, np.float32(0.0)) / np.float32(90.0)) * np.float32(SKY_H - 1)
    # azimuth in [-180, 180] minus a rotation in [0, 360): +720 keeps the column positive
    azimuth = np.arctan2(dy, dx) * np.float32(180 / math.pi)
    col = (azimuth + np.float32(720.0 - sky.rotation_deg)) * np.float32(SKY_W / 360.0)
    return cv2.remap(pano, col, row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP), el, col


def _distant_hills(
    bank: BackgroundBank,
    out: np.ndarray,
    el: np.ndarray,
    col: np.ndarray,
    ground: object,
    haze: object,
    air: np.ndarray,
    light_rgb: np.ndarray,
) -> None:
    """Blend a hazy band of hills/treelines (about 12 km away) just above the horizon, in place."""
    profile = bank.hills[ground.index % len(bank.hills)]
    # only the rows of the band: from the horizon to the highest hill top
    band = (el >= np.float32(-0.05)) & (el < np.float32(profile.max()))
    rows = np.flatnonzero(band.any(axis=1))
    if rows.size == 0:
        return
    sl = slice(int(rows[0]), int(rows[-1]) + 1)
    el, col, region = el[sl], col[sl], out[sl]
    i0 = col.astype(np.int32)
    frac = col - i0
    i0 %= SKY_W
    top = profile[i0] * (1 - frac) + profile[(i0 + 1) % SKY_W] * frac  # degrees above the horizon
    alpha = np.clip((top - el) / np.float32(0.12), 0.0, 1.0) * (el >= np.float32(-0.05))
    if not alpha.any():
        return
    base = np.array([62, 80, 60], np.float32) * light_rgb * np.asarray(ground.tint, np.float32)
    colour = air + (base - air) * np.float32(math.exp(-haze.beta_per_m * 12000.0))
    blended = region + (colour - region.astype(np.float32)) * alpha[..., None]
    region[...] = np.clip(blended, 0, 255).astype(np.uint8)


def ground_light(light: object | None) -> np.ndarray:
    """(3,) RGB factor lighting the ground like the turbines: ambient + diffuse * sun elevation term.

    Normalised so that a typical midday sun (ambient 0.6, diffuse 0.45 at 45 degrees) gives ~1.
    """
    if light is None:
        return np.ones(3, np.float32)
    sun = max(math.sin(math.radians(light.sun_elevation_deg)), 0.0)
    rgb = light.ambient + light.diffuse * sun * np.asarray(light.colour, np.float32)
    return (rgb / 0.92).astype(np.float32)


def background(
    bank: BackgroundBank,
    cam: CameraParams,
    sky: object,
    ground: object,
    haze: object,
    scale: int = 2,
    light: object | None = None,
    shadow: tuple[np.ndarray, float] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Sky + hazed ground image at ``1/scale`` resolution.

    Args:
        bank: texture bank.
        cam: camera (image size taken from it).
        sky, ground, haze: :class:`~wtkit.sim.params.SkyParams`, ``GroundParams``, ``HazeParams``.
        scale: subsampling factor (the background is smooth; the caller resizes it).
        light: :class:`~wtkit.sim.params.LightParams` shading the ground (None: unlit textures).
        shadow: ``(mask, factor)``: (H/scale, W/scale) uint8 mask of shadowed ground and the
            brightness factor there (see :mod:`wtkit.sim.shadows`).

    Returns:
        ``(rgb, airlight)``: (H/scale, W/scale, 3) uint8 background and the (3,) float32 haze colour.
    """
    kind, idx = sky.kind, sky.index % len(bank.skies[sky.kind])
    air = bank.horizon_colour(kind, idx)
    rays = cam.ray_components(scale)
    dx, dy, dz, fwd = rays
    below = dz < -1e-6
    light_rgb = ground_light(light)
    # the sky only where a row shows some: the ground replaces every pixel below the horizon
    sky_rows = np.flatnonzero(~below.all(axis=1))
    out = np.empty((*dz.shape, 3), np.uint8)
    if sky_rows.size:
        ssl = slice(int(sky_rows[0]), int(sky_rows[-1]) + 1)
        out[ssl], el, col = sky_image(bank, cam, sky, scale, (dx[ssl], dy[ssl], dz[ssl], fwd))
        if not ground.offshore:
            _distant_hills(bank, out[ssl], el, col, ground, haze, air, light_rgb)
    rows = np.flatnonzero(below.any(axis=1))
    if rows.size == 0:
        return out, air
    sl = slice(int(rows[0]), int(rows[-1]) + 1)
    dx, dy, dz, below = dx[sl], dy[sl], dz[sl], below[sl]
    neg, n2, dist, gx, gy = ground_hits(cam, ground, dx, dy, dz)
    f = np.float32(cam.focal_px() / scale)
    # metres of ground per pixel along the view; textures fade out where it exceeds the texel size
    footprint = dist * n2 / (f * neg * np.sqrt(n2))
    tint = np.asarray(ground.tint, np.float32) * light_rgb
    # a low-frequency brightness modulation with a period unrelated to the texture tile hides tiling
    lx, ly = wrap_coords(gx / np.float32(11.3), GROUND_N), wrap_coords(gy / np.float32(11.3), GROUND_N)
    patch = cv2.remap(
        bank.sea[(ground.index + 1) % len(bank.sea)], lx, ly, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP
    )
    # every factor below is a per-pixel scalar times a constant colour: combine the scalars in 2-D
    # and touch the 3-channel image only once
    trans = np.exp(-np.float32(haze.beta_per_m) * dist)  # haze transmittance
    keep = trans if shadow is None else trans * (
        np.float32(1.0) - np.float32(1.0 - shadow[1]) * shadow[0][sl]
    )
    if ground.offshore:
        m = np.float32(SEA_M_PER_PX)
        tex = bank.sea[ground.index % len(bank.sea)]
        wave = cv2.remap(
            tex,
            wrap_coords(gx / m, GROUND_N),
            wrap_coords(gy / m, GROUND_N),
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_WRAP,
        )
        fade = np.clip(np.float32(2.0) * m / np.maximum(footprint, np.float32(1e-6)), 0.0, 1.0)
        grazing = -dz / np.sqrt(n2)
        fresnel = (1.0 - grazing) ** 5
        base = bank.sea_colour[ground.index % len(bank.sea_colour)] * tint
        refl = np.float32(0.15) + np.float32(0.85) * fresnel  # reflected horizon (air * 0.9)
        k = (np.float32(1.0) + np.float32(0.25) * wave * fade) * keep
        lit = (np.float32(1.0) + np.float32(0.12) * patch) * (np.float32(1.0) - refl) * k
        weights = np.stack([lit, refl * k, np.float32(1.0) - trans], axis=-1)
        colours = np.stack([base, air * np.float32(0.9), air]).astype(np.float32)
        col_g = weights @ colours
    else:
        m = np.float32(LAND_M_PER_PX)
        i = ground.index % len(bank.land)
        mx, my = wrap_coords(gx / m, GROUND_N), wrap_coords(gy / m, GROUND_N)
        fx, fy = cv2.convertMaps(mx, my, cv2.CV_16SC2)  # fixed-point once for both lookups
        sharp = cv2.remap(bank.land[i], fx, fy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        soft = cv2.remap(bank.land_blur[i], fx, fy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        fade = np.clip(np.float32(1.5) * m / np.maximum(footprint, np.float32(1e-6)), 0.0, 1.0)
        mix = cv2.blendLinear(sharp, soft, fade, np.float32(1.0) - fade)  # sharp texture up close
        if ground.dryness > 0.0:
            mix = cv2.transform(mix, dry_land(ground.dryness))
        k = (np.float32(1.0) + np.float32(0.18) * patch) * keep
        col_g = mix.astype(np.float32) * (k[..., None] * tint) + (np.float32(1.0) - trans)[..., None] * air
    region = out[sl]  # whole rows: contiguous, written in place
    cv2.copyTo(cv2.convertScaleAbs(col_g), below.view(np.uint8), region)  # col_g >= 0: saturating cast
    return out, air


DRY_SOIL = (1.15, 1.0, 0.78)  # relative RGB of dry soil and scrub at equal luminance (ochre-grey)


def dry_land(dryness: float) -> np.ndarray:
    """(3, 3) float32 colour matrix turning land colours ``dryness`` (0-1) of the way to dry soil and scrub.

    Dry land keeps each colour's luminance (Rec. 601 weights) and takes the hue of :data:`DRY_SOIL`:
    the green patchwork becomes the ochre, grey and olive of Mediterranean hills (the WTA photographs)
    while its pattern and brightness stay.
    """
    dry = np.outer(np.asarray(DRY_SOIL, np.float64), [0.299, 0.587, 0.114])
    return ((1.0 - dryness) * np.eye(3) + dryness * dry).astype(np.float32)


def ground_hits(
    cam: CameraParams, ground: object, dx: np.ndarray, dy: np.ndarray, dz: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where pixel rays (components ``dx, dy, dz`` of :meth:`CameraParams.ray_components`) meet the ground z=0.

    Returns:
        ``(neg, n2, dist, gx, gy)`` (float32): ``-dz`` clamped to >= 1e-6, the squared length of the
        ray components, the ray length to the ground (m; planar depth capped at 200 km), and the
        hit point in the ground textures' frame (``ground.rotation_deg`` and ``ground.offset_xy_m``
        applied, m).
    """
    cz = np.float32(max(cam.position[2], 1e-3))
    neg = np.maximum(-dz, np.float32(1e-6))
    t = np.minimum(cz / neg, np.float32(2.0e5))  # planar depth to z=0
    n2 = dx * dx + dy * dy + dz * dz
    dist = t * np.sqrt(n2)  # ray length (m)
    rot = math.radians(ground.rotation_deg)
    c, s = np.float32(math.cos(rot)), np.float32(math.sin(rot))
    wx = np.float32(cam.position[0]) + t * dx
    wy = np.float32(cam.position[1]) + t * dy
    gx = wx * c - wy * s + np.float32(ground.offset_xy_m[0])
    gy = wx * s + wy * c + np.float32(ground.offset_xy_m[1])
    return neg, n2, dist, gx, gy


def ground_depth(cam: CameraParams) -> np.ndarray:
    """(H, W) float32 planar depth (m) of the plane z=0 along each pixel ray; inf where the ray misses it."""
    f = cam.focal_px()
    r = cam.rotation().astype(np.float32)
    h, w = cam.height, cam.width
    xs = ((np.arange(w, dtype=np.float32) + 0.5) - w / 2) / np.float32(f)
    ys = -((np.arange(h, dtype=np.float32) + 0.5) - h / 2) / np.float32(f)
    # -dz of the ray (unit planar depth) = row term + column term; the ground is hit where it is > 0
    row_term = r[2, 2] - ys * r[1, 2]
    col_term = -xs * r[0, 2]
    lo, hi = float(col_term.min()), float(col_term.max())
    eps = np.float32(1e-6)
    d = np.full((h, w), np.inf, np.float32)
    rows = np.flatnonzero(row_term + hi > eps)  # rows where some pixel sees the ground
    if rows.size == 0:
        return d
    sl = slice(int(rows[0]), int(rows[-1]) + 1)
    neg = np.add.outer(row_term[sl], col_term)
    cz = np.float32(max(cam.position[2], 1e-3))
    if float(row_term[sl].min()) + lo > eps:  # every pixel of these rows sees the ground
        np.divide(cz, neg, out=d[sl])
    else:
        np.divide(cz, neg, out=d[sl], where=neg > eps)
    return d
