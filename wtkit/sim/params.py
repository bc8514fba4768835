"""Sampled scene parameters: every random choice of one image, drawn from one numpy Generator.

:func:`sample_scene` is the only function that consumes randomness; rendering is a pure
function of the returned :class:`SceneParams` (the sensor effects use ``effects_seed``).
World frame: z up, metres, main turbine's tower base at the origin, sea level / ground at z=0.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wtkit.sim.camera import CameraParams, sphere_in_view
from wtkit.sim.config import REFERENCE_NAMES, CameraConfig, SceneConfig, TurbineConfig
from wtkit.sim.turbine import REFERENCES, blended_chord_table

SKY_KINDS = ("clear", "overcast", "dusk", "cloudy")
BLEND_WEIGHTS = (0.2, 0.35, 0.5)

RAL_7035 = (203 / 255, 208 / 255, 204 / 255)
RAL_9010 = (241 / 255, 236 / 255, 225 / 255)
RAL_9016 = (246 / 255, 246 / 255, 246 / 255)


@dataclass(frozen=True)
class TurbineParams:
    """Dimensions, pose and paint of one turbine (metres, degrees, world frame)."""

    reference: str
    blend_reference: str | None
    blend_weight: float
    base_xyz: tuple[float, float, float]
    rotor_radius_m: float
    hub_radius_m: float
    hub_height_m: float
    tower_base_radius_m: float
    tower_top_radius_m: float
    overhang_m: float
    nacelle_lwh_m: tuple[float, float, float]
    chord_s: tuple[float, ...]
    chord: tuple[float, ...]
    twist_deg: tuple[float, float]
    prebend_m: float
    yaw_deg: float  # azimuth of the upwind rotor axis (0 = +x, 90 = +y)
    tilt_deg: float
    precone_deg: float
    pitch_deg: float
    azimuth_deg: float  # blade 0 angle from "up", clockwise seen from upwind
    colour: tuple[float, float, float]
    tp_height_m: float  # transition piece height above sea level; 0 = onshore, none

    @property
    def chord_table(self) -> tuple[np.ndarray, np.ndarray]:
        """``(stations, normalised chords)`` for :func:`wtkit.sim.turbine.planform`."""
        return np.asarray(self.chord_s), np.asarray(self.chord)


@dataclass(frozen=True)
class LightParams:
    """Sun and ambient light. ``direction`` points from the scene towards the sun (unit)."""

    direction: tuple[float, float, float]
    sun_elevation_deg: float
    sun_azimuth_deg: float
    colour: tuple[float, float, float]
    ambient: float
    diffuse: float
    specular: float
    shadow: bool


@dataclass(frozen=True)
class SkyParams:
    """Which panorama of the sky bank, and how it is rotated (degrees of azimuth)."""

    kind: str
    index: int
    rotation_deg: float


@dataclass(frozen=True)
class GroundParams:
    """Sea or land below the turbines; texture choice from the bank and its placement."""

    offshore: bool
    index: int
    offset_xy_m: tuple[float, float]
    rotation_deg: float
    tint: tuple[float, float, float]


@dataclass(frozen=True)
class HazeParams:
    """Depth-based haze: transmittance ``exp(-beta * depth)`` towards the sky's horizon colour."""

    visibility_km: float
    beta_per_m: float


@dataclass(frozen=True)
class SceneParams:
    """All sampled parameters of one image (JSON-serialisable through :meth:`to_dict`)."""

    turbine: TurbineParams
    distractors: tuple[TurbineParams, ...]
    camera: CameraParams
    light: LightParams
    sky: SkyParams
    ground: GroundParams
    haze: HazeParams
    effects_seed: int

    @property
    def turbines(self) -> tuple[TurbineParams, ...]:
        """Main turbine first, then the distractors."""
        return (self.turbine, *self.distractors)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of floats, ints, strings, bools and lists (fields in declaration order)."""
        return _plain(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SceneParams:
        """Inverse of :meth:`to_dict`."""

        def tup(v: Any) -> Any:
            return tuple(tup(x) for x in v) if isinstance(v, list) else v

        def make(tp: type, d: dict[str, Any]) -> Any:
            return tp(**{k: tup(v) for k, v in d.items()})

        return cls(
            turbine=make(TurbineParams, data["turbine"]),
            distractors=tuple(make(TurbineParams, d) for d in data["distractors"]),
            camera=make(CameraParams, data["camera"]),
            light=make(LightParams, data["light"]),
            sky=make(SkyParams, data["sky"]),
            ground=make(GroundParams, data["ground"]),
            haze=make(HazeParams, data["haze"]),
            effects_seed=int(data["effects_seed"]),
        )


@functools.cache
def _field_names(tp: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(tp))


def _plain(obj: Any) -> Any:
    t = type(obj)
    if t is float or t is int or t is str or t is bool or obj is None:
        return obj
    if t is tuple or t is list:
        return [_plain(v) for v in obj]
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {k: _plain(getattr(obj, k)) for k in _field_names(t)}
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj)
    return obj


@functools.cache
def _chord_table(name: str, other: str | None, weight: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """:func:`blended_chord_table` as tuples of floats (a small, finite set: cached)."""
    s_grid, chord = blended_chord_table(name, other, weight)
    return tuple(float(v) for v in s_grid), tuple(float(v) for v in chord)


def _u(rng: np.random.Generator, r: tuple[float, float]) -> float:
    return float(rng.uniform(r[0], r[1])) if r[1] > r[0] else float(r[0])


def _log_u(rng: np.random.Generator, r: tuple[float, float]) -> float:
    return float(math.exp(rng.uniform(math.log(r[0]), math.log(r[1])))) if r[1] > r[0] else float(r[0])


def colour_temperature_rgb(kelvin: float) -> tuple[float, float, float]:
    """Approximate linear RGB (max channel 1) of a black body at ``kelvin``."""
    k = [2000, 2500, 3500, 4500, 5500, 6500, 8000, 12000]
    r = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.90, 0.78]
    g = [0.50, 0.62, 0.76, 0.86, 0.94, 1.0, 0.93, 0.86]
    b = [0.18, 0.36, 0.56, 0.74, 0.88, 1.0, 1.0, 1.0]
    return float(np.interp(kelvin, k, r)), float(np.interp(kelvin, k, g)), float(np.interp(kelvin, k, b))


def sample_turbine(
    rng: np.random.Generator,
    cfg: TurbineConfig,
    offshore: bool,
    base_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0),
    yaw_deg: float | None = None,
) -> TurbineParams:
    """Draw one turbine around a reference design (scale, hub height, planform blend, pose, paint)."""
    w = np.asarray(cfg.reference_weights, dtype=np.float64)
    ref_i = int(rng.choice(len(REFERENCE_NAMES), p=w / w.sum()))
    ref = REFERENCES[REFERENCE_NAMES[ref_i]]
    blend_name, blend_w = None, 0.0
    if rng.random() < cfg.blend_prob:  # blend weights are quantised: the blade meshes form a small library
        blend_name = [n for n in REFERENCE_NAMES if n != ref.name][int(rng.integers(2))]
        blend_w = float(rng.choice(BLEND_WEIGHTS))
    s_grid, chord = _chord_table(ref.name, blend_name, blend_w)
    scale = _u(rng, cfg.scale)
    hh = _u(rng, cfg.hub_height_factor)
    feather = rng.random() < cfg.feather_prob
    pitch = float(rng.uniform(80.0, 90.0)) if feather else _u(rng, cfg.pitch_deg)
    if rng.random() < cfg.white_prob:
        base_col = RAL_9010 if rng.random() < 0.5 else RAL_9016
    else:
        base_col = RAL_7035
    jit = (
        1.0
        + rng.uniform(-cfg.colour_jitter, cfg.colour_jitter, 3)
        + rng.uniform(-cfg.colour_jitter, cfg.colour_jitter)
    )
    colour = tuple(max(0.0, min(1.0, float(c * j))) for c, j in zip(base_col, jit, strict=True))
    tp = _u(rng, cfg.offshore_tp_height_m) if offshore else 0.0
    if yaw_deg is None:
        yaw_deg = float(rng.uniform(0.0, 360.0))
    return TurbineParams(
        reference=ref.name,
        blend_reference=blend_name,
        blend_weight=blend_w,
        base_xyz=tuple(float(v) for v in base_xyz),
        rotor_radius_m=ref.rotor_radius_m * scale,
        hub_radius_m=ref.hub_radius_m * scale,
        hub_height_m=ref.hub_height_m * scale * hh,
        tower_base_radius_m=ref.tower_base_radius_m * scale,
        tower_top_radius_m=ref.tower_top_radius_m * scale,
        overhang_m=ref.overhang_m * scale,
        nacelle_lwh_m=tuple(v * scale for v in ref.nacelle_lwh_m),
        chord_s=s_grid,
        chord=chord,
        twist_deg=ref.twist_deg,
        prebend_m=ref.prebend_m * scale,
        yaw_deg=float(yaw_deg % 360.0),
        tilt_deg=_u(rng, cfg.tilt_deg),
        precone_deg=_u(rng, cfg.precone_deg),
        pitch_deg=pitch,
        azimuth_deg=_u(rng, cfg.azimuth_deg),
        colour=colour,
        tp_height_m=tp,
    )


def hub_position(t: TurbineParams) -> np.ndarray:
    """Rotor apex in world coordinates (m)."""
    yaw = math.radians(t.yaw_deg)
    return np.asarray(t.base_xyz) + np.array(
        [t.overhang_m * math.cos(yaw), t.overhang_m * math.sin(yaw), t.hub_height_m]
    )


def look_at_camera(
    eye: np.ndarray,
    target: np.ndarray,
    roll_deg: float,
    fov_deg: float,
    width: int,
    height: int,
    near: float,
    far: float,
) -> CameraParams:
    """A camera at ``eye`` looking at ``target`` with ``roll_deg`` about the optical axis."""
    fwd = target - eye
    fwd = fwd / max(np.linalg.norm(fwd), 1e-12)
    z = np.array([0.0, 0.0, 1.0])
    right = np.cross(fwd, z)
    if np.linalg.norm(right) < 1e-6:
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    r = math.radians(roll_deg)
    up = math.cos(r) * up + math.sin(r) * right
    return CameraParams(
        position=tuple(float(v) for v in eye),
        target=tuple(float(v) for v in target),
        up=tuple(float(v) for v in up),
        fov_deg=float(fov_deg),
        width=int(width),
        height=int(height),
        near=float(near),
        far=float(far),
    )


def sample_camera(
    rng: np.random.Generator, cfg: CameraConfig, t: TurbineParams, width: int, height: int
) -> CameraParams:
    """Place the camera by apparent rotor size, view direction relative to the rotor and elevation."""
    fov = _u(rng, cfg.fov_deg)
    px = _log_u(rng, cfg.rotor_px) if cfg.log_uniform_size else _u(rng, cfg.rotor_px)
    f = 0.5 * height / math.tan(math.radians(fov) / 2)
    dist = max(2 * t.rotor_radius_m * f / px, cfg.min_distance_m)
    az = math.radians(t.yaw_deg + _u(rng, cfg.view_yaw_deg))
    el = math.radians(_u(rng, cfg.elevation_deg))
    hub = hub_position(t)
    eye = hub + dist * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    eye[2] = min(max(eye[2], cfg.min_height_m), max(cfg.max_height_m, cfg.min_height_m))
    fwd = hub - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= max(np.linalg.norm(right), 1e-9)
    up = np.cross(right, fwd)
    jr = _u(rng, cfg.target_jitter) * t.rotor_radius_m
    ja = rng.uniform(0.0, 2 * math.pi)
    target = hub + jr * (math.cos(ja) * right + math.sin(ja) * up)
    if rng.random() < cfg.tower_look_prob:
        target = np.asarray(t.base_xyz) + np.array([0.0, 0.0, rng.uniform(0.15, 0.8) * t.hub_height_m])
    return look_at_camera(eye, target, _u(rng, cfg.roll_deg), fov, width, height, cfg.near_m, cfg.far_m)


def _place_distractors(
    rng: np.random.Generator, cfg: SceneConfig, main: TurbineParams, cam: CameraParams, offshore: bool
) -> list[TurbineParams]:
    dc = cfg.distractors
    eye = np.asarray(cam.position)
    fwd = np.asarray(cam.target) - eye
    heading = math.atan2(fwd[1], fwd[0])
    hfov = math.atan(math.tan(math.radians(cam.fov_deg) / 2) * cam.width / cam.height)
    main_xy = np.asarray(main.base_xyz[:2])
    d_main = float(np.linalg.norm(main_xy - eye[:2]))
    placed: list[TurbineParams] = [main]
    n = int(rng.integers(dc.count[0], dc.count[1] + 1))
    slots = [("bg", dc.distance_factor)] * n
    if rng.random() < dc.occluder_prob:
        slots.append(("fg", (0.35, 0.8)))
    out = []
    for kind, factor in slots:
        if rng.random() < dc.same_model_prob:
            proto = sample_turbine(rng, dataclasses.replace(cfg.turbine, scale=(1.0, 1.0)), offshore)
            proto = dataclasses.replace(
                main, azimuth_deg=proto.azimuth_deg, pitch_deg=proto.pitch_deg, tp_height_m=main.tp_height_m
            )
        else:
            proto = sample_turbine(rng, cfg.turbine, offshore)
        yaw = main.yaw_deg + float(rng.normal(0.0, dc.yaw_jitter_deg))
        for _ in range(8):
            r = max(_u(rng, factor) * d_main, 30.0 + proto.rotor_radius_m)
            if kind == "fg":  # near the line of sight to the main turbine, so it overlaps
                ang = heading + float(rng.normal(0.0, 0.6)) * (main.rotor_radius_m / max(d_main, 1.0))
            else:
                ang = heading + float(rng.uniform(-1.1, 1.1)) * hfov
            xy = eye[:2] + r * np.array([math.cos(ang), math.sin(ang)])
            ok = (
                all(
                    np.linalg.norm(xy - np.asarray(o.base_xyz[:2]))
                    >= dc.spacing_rotor_diameters * (o.rotor_radius_m + proto.rotor_radius_m)
                    for o in placed
                )
                and np.linalg.norm(xy - eye[:2]) > proto.rotor_radius_m + 20.0
            )
            if ok:
                t = dataclasses.replace(
                    proto, base_xyz=(float(xy[0]), float(xy[1]), 0.0), yaw_deg=yaw % 360.0
                )
                placed.append(t)
                out.append(t)
                break
    return out


def sample_scene(rng: np.random.Generator, cfg: SceneConfig, width: int, height: int) -> SceneParams:
    """Draw all parameters of one image from ``rng``.

    Args:
        rng: the image's generator, e.g. ``numpy.random.default_rng([seed, index])``.
        cfg: randomisation ranges.
        width, height: rendered image size (pixels); the camera distance depends on them.

    Returns:
        Frozen :class:`SceneParams`. For a world with a camera chosen later (a drone), use
        ``Simulator.build(params)`` and ``Simulator.render_view(camera)``.
    """
    if width <= 0 or height <= 0:
        from wtkit.errors import ConfigError

        raise ConfigError(f"image size: {width}x{height} (expected positive width and height in pixels)")
    env = cfg.environment
    offshore = bool(rng.random() < env.offshore_prob)
    main = sample_turbine(rng, cfg.turbine, offshore)
    cam = sample_camera(rng, cfg.camera, main, width, height)

    kw = np.asarray(cfg.sky.kind_weights, dtype=np.float64)
    kind = SKY_KINDS[int(rng.choice(len(SKY_KINDS), p=kw / kw.sum()))]
    sky = SkyParams(kind, int(rng.integers(cfg.sky.bank_size)), float(rng.uniform(0.0, 360.0)))

    lc = cfg.light
    ambient, diffuse, specular = _u(rng, lc.ambient), _u(rng, lc.diffuse), _u(rng, lc.specular)
    if kind == "dusk":
        elev, azim = _u(rng, lc.dusk_sun_elevation_deg), sky.rotation_deg
        colour = colour_temperature_rgb(float(rng.uniform(2500.0, 3500.0)))
    else:
        elev, azim = _u(rng, lc.sun_elevation_deg), float(rng.uniform(0.0, 360.0))
        colour = colour_temperature_rgb(_u(rng, lc.colour_temperature_k))
    if kind == "overcast":
        diffuse, ambient, specular = diffuse / 3, min(1.0, ambient + 0.15), 0.0
    shadow = bool(rng.random() < lc.shadow_prob) and kind != "overcast"
    e, a = math.radians(elev), math.radians(azim)
    light = LightParams(
        direction=(math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)),
        sun_elevation_deg=elev,
        sun_azimuth_deg=azim % 360.0,
        colour=colour,
        ambient=ambient,
        diffuse=diffuse,
        specular=specular,
        shadow=shadow,
    )
    ground = GroundParams(
        offshore=offshore,
        index=int(rng.integers(cfg.sky.bank_size)),
        offset_xy_m=(float(rng.uniform(0, 4096)), float(rng.uniform(0, 4096))),
        rotation_deg=float(rng.uniform(0.0, 360.0)),
        tint=tuple(float(v) for v in rng.uniform(0.9, 1.1, 3)),
    )
    vis = _log_u(rng, env.visibility_km) if env.haze_log_uniform else _u(rng, env.visibility_km)
    haze = HazeParams(visibility_km=vis, beta_per_m=3.912 / (vis * 1000.0))
    distractors = _place_distractors(rng, cfg, main, cam, offshore)
    far_needed = max(
        [
            np.linalg.norm(np.asarray(t.base_xyz) - np.asarray(cam.position))
            + t.rotor_radius_m
            + t.hub_height_m
            for t in (main, *distractors)
        ]
    )
    if far_needed > cam.far:
        cam = dataclasses.replace(cam, far=float(far_needed * 1.1))
    effects_seed = int(rng.integers(0, 2**31 - 1))
    # drawn last, so that all other parameters are those of the same index without it
    if rng.random() < cfg.camera.background_prob:
        cam = look_away(rng, cam, (main, *distractors))
    return SceneParams(
        turbine=main,
        distractors=tuple(distractors),
        camera=cam,
        light=light,
        sky=sky,
        ground=ground,
        haze=haze,
        effects_seed=effects_seed,
    )


def turbine_sphere(t: TurbineParams) -> tuple[np.ndarray, float]:
    """``(centre, radius)`` (m) of a sphere enclosing the whole turbine, with a 20 m margin."""
    centre = np.asarray(t.base_xyz, dtype=np.float64) + [0.0, 0.0, 0.5 * t.hub_height_m]
    return centre, 0.5 * t.hub_height_m + t.rotor_radius_m + t.overhang_m + 20.0


def look_away(
    rng: np.random.Generator, cam: CameraParams, turbines: tuple[TurbineParams, ...], tries: int = 12
) -> CameraParams:
    """The camera turned so that no turbine is in view (a background image).

    A camera inside a turbine's bounding sphere first backs out of it (radially, to 1.1 radii).
    Headings are drawn around the direction opposite to the original view, pitches from slightly
    down (ground or sea with the horizon) to up (sky); the first one whose frustum misses every
    turbine's bounding sphere is used. When none does (a camera inside a dense farm), the camera
    looks steeply up.
    """
    eye = np.asarray(cam.position, dtype=np.float64)
    fwd = np.asarray(cam.target, dtype=np.float64) - eye
    heading = math.atan2(fwd[1], fwd[0])
    spheres = [turbine_sphere(t) for t in turbines]
    for centre, radius in spheres:
        away = eye - centre
        dist = float(np.linalg.norm(away))
        if dist < 1.1 * radius:
            away = away / dist if dist > 1e-6 else np.array([1.0, 0.0, 0.0])
            eye = centre + 1.1 * radius * away
            eye[2] = max(eye[2], 2.0)
    roll = float(rng.uniform(-3.0, 3.0))
    for k in range(tries + 1):
        if k < tries:
            yaw = heading + math.pi + math.radians(float(rng.uniform(-90.0, 90.0)))
            pitch = math.radians(float(rng.uniform(-12.0, 25.0)))
        else:
            yaw, pitch = heading + math.pi, math.radians(80.0)
        d = np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
        view = look_at_camera(
            eye, eye + 100.0 * d, roll, cam.fov_deg, cam.width, cam.height, cam.near, cam.far
        )
        if not any(sphere_in_view(view, c, r) for c, r in spheres):
            break
    return view
