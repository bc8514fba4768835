"""Sampling one image's scene: camera placement, the wind farm around the main turbine, light, sky,
ground and haze, all drawn from one numpy Generator.

:func:`sample_scene` draws every random choice of an image; rendering is a pure function of the
returned :class:`~wtkit.sim.params.SceneParams` (the sensor effects use ``effects_seed``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from wtkit.sim.camera import CameraParams, sphere_in_view
from wtkit.sim.config import CameraConfig, PylonConfig, SceneConfig
from wtkit.sim.params import (
    SKY_KINDS,
    GroundParams,
    HazeParams,
    LightParams,
    SceneParams,
    SkyParams,
    TurbineParams,
    colour_temperature_rgb,
    hub_position,
    log_uniform,
    sample_turbine,
    uniform,
)
from wtkit.sim.pylons import PylonParams
from wtkit.sim.world import blade_rotation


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
    fov = uniform(rng, cfg.fov_deg)
    px = log_uniform(rng, cfg.rotor_px) if cfg.log_uniform_size else uniform(rng, cfg.rotor_px)
    f = 0.5 * height / math.tan(math.radians(fov) / 2)
    dist = max(2 * t.rotor_radius_m * f / px, cfg.min_distance_m)
    az = math.radians(t.yaw_deg + uniform(rng, cfg.view_yaw_deg))
    el = math.radians(uniform(rng, cfg.elevation_deg))
    hub = hub_position(t)
    eye = hub + dist * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    eye[2] = min(max(eye[2], cfg.min_height_m), max(cfg.max_height_m, cfg.min_height_m))
    fwd = hub - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= max(np.linalg.norm(right), 1e-9)
    up = np.cross(right, fwd)
    jr = uniform(rng, cfg.target_jitter) * t.rotor_radius_m
    ja = rng.uniform(0.0, 2 * math.pi)
    target = hub + jr * (math.cos(ja) * right + math.sin(ja) * up)
    if rng.random() < cfg.tower_look_prob:
        target = np.asarray(t.base_xyz) + np.array([0.0, 0.0, rng.uniform(0.15, 0.8) * t.hub_height_m])
    return look_at_camera(eye, target, uniform(rng, cfg.roll_deg), fov, width, height, cfg.near_m, cfg.far_m)


def sample_blade_closeup(
    rng: np.random.Generator, cfg: CameraConfig, t: TurbineParams, width: int, height: int
) -> CameraParams:
    """A camera a few metres from a point on one blade, looking at it: the blade fills the frame.

    The point lies on blade 0, 1 or 2 at ``blade_closeup_span`` of the rotor radius from the hub;
    the camera stands ``blade_closeup_distance_m`` from it in the direction given by
    ``view_yaw_deg`` (relative to the rotor axis) and ``elevation_deg``, no lower than
    ``min_height_m``, and looks at a point slid up to a tenth of the radius along the blade.
    """
    span = blade_rotation(t, int(rng.integers(3)))[:, 2]
    point = hub_position(t) + max(uniform(rng, cfg.blade_closeup_span) * t.rotor_radius_m, t.hub_radius_m) * span
    fov = uniform(rng, cfg.fov_deg)
    dist = uniform(rng, cfg.blade_closeup_distance_m)
    az = math.radians(t.yaw_deg + uniform(rng, cfg.view_yaw_deg))
    el = math.radians(uniform(rng, cfg.elevation_deg))
    eye = point + dist * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    eye[2] = max(eye[2], cfg.min_height_m)
    target = point + float(rng.uniform(-0.1, 0.1)) * t.rotor_radius_m * span
    return look_at_camera(eye, target, uniform(rng, cfg.roll_deg), fov, width, height, cfg.near_m, cfg.far_m)


def sample_pylons(
    rng: np.random.Generator,
    cfg: PylonConfig,
    cam: CameraParams,
    keep_out: list[tuple[float, float, float]],
) -> PylonParams | None:
    """A power line crossing the camera's view, or None when it would stand inside ``keep_out``.

    Args:
        rng: the image's generator (called only when the scene has pylons).
        cfg: the scene's pylon ranges.
        cam: the image's camera; the line's middle lies in its horizontal field of view.
        keep_out: ``(x, y, radius)`` discs (m) no pylon may stand in (turbines, the camera).
    """
    eye = np.asarray(cam.position, dtype=np.float64)
    fwd = np.asarray(cam.target, dtype=np.float64) - eye
    heading = math.atan2(fwd[1], fwd[0])
    hfov = math.atan(math.tan(math.radians(cam.fov_deg) / 2) * cam.width / cam.height)
    n = int(rng.integers(cfg.count[0], cfg.count[1] + 1))
    span = uniform(rng, cfg.span_m)
    route = float(rng.uniform(0.0, 180.0))
    dist = log_uniform(rng, cfg.distance_m)
    ang = heading + float(rng.uniform(-1.0, 1.0)) * hfov
    mid = eye[:2] + dist * np.array([math.cos(ang), math.sin(ang)])
    along = np.array([math.cos(math.radians(route)), math.sin(math.radians(route))])
    phase = float(rng.uniform(0.0, 1.0))
    feet = [mid + (k - (n - 1) / 2 + phase - 0.5) * span * along for k in range(n)]
    clear = [all(math.hypot(f[0] - x, f[1] - y) > r for x, y, r in keep_out) for f in feet]
    positions = tuple((float(f[0]), float(f[1])) for f, ok in zip(feet, clear, strict=True) if ok)
    if len(positions) < 1:
        return None
    kept = [k for k, ok in enumerate(clear) if ok]
    links = tuple(b - a == 1 for a, b in zip(kept, kept[1:], strict=False))
    height = uniform(rng, cfg.height_m)
    n_arms = int(rng.integers(1, 4))
    levels = tuple(sorted(float(v) for v in rng.uniform(0.55, 0.88, n_arms)))
    arms = tuple(float(rng.uniform(0.12, 0.24)) * height for _ in range(n_arms))
    grey = float(rng.uniform(0.42, 0.72))
    steel = tuple(float(np.clip(grey * j, 0.0, 1.0)) for j in rng.uniform(0.96, 1.04, 3))
    wire = float(rng.uniform(0.2, 0.8))
    return PylonParams(
        positions_xy=positions,
        heading_deg=route,
        height_m=height,
        base_half_width_m=float(rng.uniform(0.07, 0.12)) * height,
        arm_levels=levels,
        arm_half_length_m=arms,
        sag=uniform(rng, cfg.sag),
        steel_colour=steel,
        wire_colour=(wire, wire, wire),
        links=links,
    )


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
            r = max(uniform(rng, factor) * d_main, 30.0 + proto.rotor_radius_m)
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
    if cfg.camera.blade_closeup_prob > 0 and rng.random() < cfg.camera.blade_closeup_prob:
        cam = sample_blade_closeup(rng, cfg.camera, main, width, height)

    kw = np.asarray(cfg.sky.kind_weights, dtype=np.float64)
    kind = SKY_KINDS[int(rng.choice(len(SKY_KINDS), p=kw / kw.sum()))]
    sky = SkyParams(kind, int(rng.integers(cfg.sky.bank_size)), float(rng.uniform(0.0, 360.0)))

    lc = cfg.light
    ambient, diffuse, specular = uniform(rng, lc.ambient), uniform(rng, lc.diffuse), uniform(rng, lc.specular)
    if kind == "dusk":
        elev, azim = uniform(rng, lc.dusk_sun_elevation_deg), sky.rotation_deg
        colour = colour_temperature_rgb(float(rng.uniform(2500.0, 3500.0)))
    else:
        elev, azim = uniform(rng, lc.sun_elevation_deg), float(rng.uniform(0.0, 360.0))
        colour = colour_temperature_rgb(uniform(rng, lc.colour_temperature_k))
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
    vis = log_uniform(rng, env.visibility_km) if env.haze_log_uniform else uniform(rng, env.visibility_km)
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
    pylons = None
    if cfg.pylons.prob > 0 and not offshore and rng.random() < cfg.pylons.prob:
        keep_out = [(t.base_xyz[0], t.base_xyz[1], t.rotor_radius_m + 15.0) for t in (main, *distractors)]
        pylons = sample_pylons(rng, cfg.pylons, cam, [*keep_out, (cam.position[0], cam.position[1], 15.0)])
    detail = uniform(rng, env.ground_detail) if env.ground_detail[1] > 0 and not offshore else 0.0
    if env.dry_land[1] > 0 and not offshore:
        ground = dataclasses.replace(ground, dryness=uniform(rng, env.dry_land))
    return SceneParams(
        turbine=main,
        distractors=tuple(distractors),
        camera=cam,
        light=light,
        sky=sky,
        ground=ground,
        haze=haze,
        effects_seed=effects_seed,
        pylons=pylons,
        ground_detail=detail,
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
