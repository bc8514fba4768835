"""The Simulator: one pybullet DIRECT client that builds turbine worlds and renders labelled frames."""

from __future__ import annotations

import logging
import math
import time

import cv2
import numpy as np

from wtkit.errors import ConfigError
from wtkit.sim.background import BackgroundBank, background, ground_light
from wtkit.sim.bullet import load_pybullet, quiet_c_output
from wtkit.sim.camera import CameraParams, linear_depth, sphere_in_view
from wtkit.sim.config import SceneConfig
from wtkit.sim.drone import Drone, DroneConfig, Wind, configure_physics
from wtkit.sim.effects import apply_effects, build_effects, haze_pixels
from wtkit.sim.frame import DepthImage, Frame, SceneObject
from wtkit.sim.geometry import TurbineGeometry
from wtkit.sim.params import SceneParams, hub_position
from wtkit.sim.pylons import draw_pylons
from wtkit.sim.sensors import BodyImage, MainTurbine
from wtkit.sim.shadows import shadow_factor, shadow_mask
from wtkit.sim.silhouette import rasterise_groups
from wtkit.sim.terrain import apply_ground_detail
from wtkit.sim.world import (
    PART_BLADE0,
    PART_HUB,
    PART_NACELLE,
    PART_TOWER,
    PART_TP,
    PARTS_PER_TURBINE,
    TurbineInfo,
    blade_infos,
    create_part,
    rotor_frame,
    turbine_parts,
)

log = logging.getLogger(__name__)


BACKGROUND_SCALE = 4  # sky and ground are computed at 1/4 resolution and resized (they are smooth)
LOD_ROTOR_PX = 150.0  # distractors whose rotor looks smaller than this (params.camera) get coarse meshes
_LOCAL_PART = {
    "tower": PART_TOWER,
    "nacelle": PART_NACELLE,
    "hub": PART_HUB,
    "tp": PART_TP,
    **{f"blade{k}": PART_BLADE0 + k for k in range(3)},
}


class Simulator:
    """Owns one pybullet DIRECT client; builds worlds from :class:`SceneParams` and renders them.

    Besides labelled frames (:meth:`render`, :meth:`render_view`) it offers the sensors a drone in
    the same world needs: :meth:`body_image` (bare depth and body ids of any camera),
    :attr:`main_turbine`, :meth:`closest_distance` between bodies, and the drone itself
    (:meth:`configure_physics`, :meth:`add_drone`, :meth:`remove_body`).

    Args:
        cfg: scene configuration (texture bank size/seed and sensor effects are read from it).
        width, height: default image size (pixels) for :meth:`render`.

    Use as a context manager or call :meth:`close`.
    """

    def __init__(self, cfg: SceneConfig, width: int, height: int) -> None:
        if width <= 0 or height <= 0:
            raise ConfigError(f"image size: {width}x{height} (expected positive width and height in pixels)")
        self.cfg = cfg
        self.width, self.height = int(width), int(height)
        with quiet_c_output():  # pybullet prints "pybullet build time: ..." when imported
            p = load_pybullet()
            self._p = p
            self.client: int = p.connect(p.DIRECT)
        self._closed = False
        self.bank = BackgroundBank.build(cfg.sky.bank_seed, cfg.sky.bank_size)
        self._effects = build_effects(cfg.effects)
        self.turbines: list[TurbineInfo] = []
        self.params: SceneParams | None = None
        self._lut = np.full(256, -1, np.int32)
        self._parts: list[list[tuple[str, object]]] = []  # per turbine: (name, PartSpec)
        self._geometry: list[TurbineGeometry | None] = []
        self._main: MainTurbine | None = None

    # -- lifecycle -------------------------------------------------------------------------
    def close(self) -> None:
        """Disconnect the pybullet client (idempotent)."""
        if not self._closed:
            self._closed = True
            try:
                self._p.disconnect(physicsClientId=self.client)
            except self._p.error:  # already gone (e.g. interpreter shutdown)
                pass

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        if not getattr(self, "_closed", True):
            self.close()

    # -- world -----------------------------------------------------------------------------
    def build(self, params: SceneParams) -> list[TurbineInfo]:
        """(Re)create the world: all turbines of ``params`` as static bodies with collision shapes.

        The camera of ``params`` is not used; render any view with :meth:`render_view`.
        Parts are scaled unit shapes from a fixed library, so rebuilding does not grow memory.
        """
        cid = self.client
        p = self._p
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(0, 0, -9.81, physicsClientId=cid)
        self.params = params
        self.turbines = []
        self._parts, self._geometry = [], []
        body_to_part: dict[int, int] = {}
        cam = params.camera
        for ti, t in enumerate(params.turbines):
            dist = float(np.linalg.norm(hub_position(t) - np.asarray(cam.position)))
            lod = (
                1 if ti > 0 and 2 * t.rotor_radius_m * cam.focal_px() / max(dist, 1e-3) < LOD_ROTOR_PX else 0
            )
            parts = turbine_parts(t, lod)
            body_ids, part_ids = {}, {}
            for part in parts:
                uid = create_part(cid, part, collision=ti == 0 or self.cfg.distractors.collision_shapes)
                pid = ti * PARTS_PER_TURBINE + _LOCAL_PART[part.name]
                body_ids[part.name], part_ids[part.name] = uid, pid
                body_to_part[uid] = pid
            self._parts.append([(q.name, q) for q in parts])
            self._geometry.append(None)
            axis, _, _ = rotor_frame(t)
            by_name = {q.name: q for q in parts}
            self.turbines.append(
                TurbineInfo(
                    base_xyz=np.asarray(t.base_xyz, dtype=np.float64),
                    hub_xyz=by_name["hub"].translation.copy(),
                    rotor_axis=axis,
                    rotor_radius_m=t.rotor_radius_m,
                    hub_height_m=t.hub_height_m,
                    tower_top_radius_m=t.tower_top_radius_m,
                    tower_base_radius_m=t.tower_base_radius_m,
                    tower_base_z_m=float(by_name["tower"].translation[2]),
                    body_ids=body_ids,
                    part_ids=part_ids,
                    blades=blade_infos(parts),
                    params=t,
                )
            )
        lut = np.full(max(max(body_to_part) + 1, 256), -1, np.int32)  # body id -> part id
        for uid, pid in body_to_part.items():
            lut[uid] = pid
        self._lut = lut
        self._main = None
        return self.turbines

    @property
    def main_turbine(self) -> MainTurbine:
        """The built world's main turbine (``turbines[0]``), frozen: hub, rotor axis, pitch, body ids."""
        if not self.turbines:
            raise RuntimeError("Simulator.main_turbine needs a world: call build(params) first")
        if self._main is None:
            self._main = MainTurbine.of(self.turbines[0])
        return self._main

    @property
    def turbine_body_ids(self) -> tuple[int, ...]:
        """Body ids of every part of every built turbine (what the drone can collide with)."""
        return tuple(int(b) for t in self.turbines for b in t.body_ids.values())

    # -- rendering -------------------------------------------------------------------------
    def camera_image(self, camera: CameraParams, shadow: bool | None = None) -> tuple:
        """The bare ``p.getCameraImage`` call used by :meth:`render_view` (pybullet's tuple)."""
        light = self.params.light if self.params is not None else None
        kw = {}
        if light is not None:
            kw = dict(
                lightDirection=list(light.direction),
                lightColor=list(light.colour),
                lightAmbientCoeff=light.ambient,
                lightDiffuseCoeff=light.diffuse,
                lightSpecularCoeff=light.specular,
                lightDistance=max(camera.far, 1000.0),
                shadow=int(light.shadow if shadow is None else shadow),
            )
        p = self._p
        return p.getCameraImage(
            camera.width,
            camera.height,
            viewMatrix=camera.pybullet_view(),
            projectionMatrix=camera.pybullet_projection(),
            renderer=p.ER_TINY_RENDERER,
            physicsClientId=self.client,
            **kw,
        )

    def body_image(self, camera: CameraParams, rgb: bool = False) -> BodyImage:
        """The bare render of ``camera`` without shadows: the bodies' planar depth (inf where none) and
        pybullet body ids (-1 where none), and with ``rgb`` the bare RGB image (:class:`BodyImage`)."""
        _, _, rgba, zbuf, seg_raw = self.camera_image(camera, shadow=False)
        h, w = camera.height, camera.width
        seg = np.asarray(seg_raw, dtype=np.int32).reshape(h, w)
        zbuf = np.asarray(zbuf, dtype=np.float32).reshape(h, w)
        depth = np.where(seg >= 0, linear_depth(zbuf, camera.near, camera.far), np.inf).astype(np.float32)
        image = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3].copy() if rgb else None
        return BodyImage(depth, seg, image)

    def render(self, params: SceneParams) -> Frame:
        """Build the world of ``params`` and render ``params.camera`` with all post-processing."""
        t0 = time.perf_counter()
        self.build(params)
        t_build = time.perf_counter() - t0
        frame = self.render_view(params.camera, effects=True)
        frame.timings["build"] = t_build
        frame.timings["total"] += t_build
        return frame

    def render_view(
        self, camera: CameraParams, effects: bool = True, effects_seed: int | None = None
    ) -> Frame:
        """Render the current world from ``camera`` (e.g. a drone's) with sky, haze and sensor effects.

        Args:
            camera: any camera; its width/height set the image size.
            effects: apply the configured sensor effects.
            effects_seed: seed of the effects; default: the built params' ``effects_seed``.
        """
        if self.params is None:
            raise RuntimeError("Simulator.render_view() needs a world: call build(params) first")
        params = self.params
        t0 = time.perf_counter()
        _, _, rgba, zbuf, seg_raw = self.camera_image(camera)
        t1 = time.perf_counter()
        h, w = camera.height, camera.width
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)
        seg_raw = np.asarray(seg_raw, dtype=np.int32).reshape(h, w)
        zbuf = np.asarray(zbuf, dtype=np.float32).reshape(h, w)
        seg = self._part_ids(seg_raw)
        body = seg_raw >= 0
        near, far = np.float32(camera.near), np.float32(camera.far)
        body_idx = np.flatnonzero(body)
        body_depth = far * near / (far - (far - near) * zbuf.reshape(-1)[body_idx])
        bg, air = background(
            self.bank,
            camera,
            params.sky,
            params.ground,
            params.haze,
            BACKGROUND_SCALE,
            params.light,
            self._ground_shadow(camera),
        )
        rgb = cv2.resize(bg, (w, h), interpolation=cv2.INTER_LINEAR) if bg.shape[:2] != (h, w) else bg
        apply_ground_detail(rgb, camera, params.ground, params.ground_detail, params.haze.beta_per_m)
        # the bodies' pixels, hazed, over the background (flat indices: bodies cover a small area)
        haze_pixels(rgb, body_idx, body_depth, params.haze.beta_per_m, air, rgba.reshape(-1, 4)[body_idx, :3])
        if params.pylons is not None:
            draw_pylons(
                rgb, camera, params.pylons, params.haze.beta_per_m, air, ground_light(params.light), body_idx,
                body_depth,
            )
        t2 = time.perf_counter()
        objects = self._objects(camera)
        t3 = time.perf_counter()
        if effects:
            rgb = apply_effects(
                self._effects, rgb, params.effects_seed if effects_seed is None else effects_seed
            )
        t4 = time.perf_counter()
        timings = {
            "render": t1 - t0,
            "post": t2 - t1,
            "labels": t3 - t2,
            "effects": t4 - t3,
            "total": t4 - t0,
        }
        depth = DepthImage(camera, body_idx, body_depth)
        return Frame(np.ascontiguousarray(rgb), depth, seg, objects, camera, timings)

    # -- physics: the drone in the same world ------------------------------------------------
    def configure_physics(self, cfg: DroneConfig) -> None:
        """Gravity and the time stepping of the drone's controller and physics (after each :meth:`build`)."""
        configure_physics(self.client, cfg)

    def add_drone(
        self, cfg: DroneConfig, position: tuple[float, float, float], yaw: float, wind: Wind | None = None
    ) -> Drone:
        """A new drone body (a sphere of ``cfg.radius_m``) at ``position`` heading ``yaw``, with its controller."""
        return Drone(self.client, cfg, position, yaw, wind)

    def remove_body(self, body: int) -> None:
        """Remove a body (e.g. a drone's, ``drone.body``) from the world."""
        self._p.removeBody(int(body), physicsClientId=self.client)

    def closest_distance(self, body: int, others: tuple[int, ...] | np.ndarray, max_distance_m: float) -> float:
        """Smallest surface-to-surface distance (m) between ``body`` and any of ``others`` (negative when
        they interpenetrate); inf when none lies within ``max_distance_m``."""
        p = self._p
        best = math.inf
        for b in others:
            for pt in p.getClosestPoints(int(body), int(b), distance=max_distance_m, physicsClientId=self.client):
                best = min(best, pt[8])
        return best

    def _turbine_geometry(self, ti: int) -> TurbineGeometry:
        """World vertices and convex pieces of turbine ``ti`` (computed once per build, on first use)."""
        geo = self._geometry[ti]
        if geo is None:
            geo = TurbineGeometry.of(self._parts[ti])
            self._geometry[ti] = geo
        return geo

    def _ground_shadow(self, camera: CameraParams) -> tuple[np.ndarray, float] | None:
        """Mask (background resolution) and brightness factor of the turbines' shadows on the ground."""
        params = self.params
        light = params.light
        if not self.cfg.light.ground_shadows or params.sky.kind == "overcast":
            return None
        parts = []
        lx, ly, lz = light.direction
        for ti, info in enumerate(self.turbines):
            # the shadow lies between the tower base and the hub's shadow point: cull it like a turbine
            tip = info.hub_xyz - info.hub_xyz[2] / max(lz, 0.02) * np.array([lx, ly, lz])
            centre = 0.5 * (info.base_xyz + tip)
            radius = 0.5 * np.linalg.norm(tip - info.base_xyz) + 1.2 * info.rotor_radius_m
            if sphere_in_view(camera, centre, radius):
                geo = self._turbine_geometry(ti)
                parts.append((geo.vertices, geo.coarse_pieces))
        mask = shadow_mask(camera, parts, light.direction, BACKGROUND_SCALE) if parts else None
        if mask is None:
            return None
        k = shadow_factor(light.ambient, light.diffuse, light.sun_elevation_deg)
        if params.ground.offshore:  # water shows shadows weakly
            k = 1.0 - 0.5 * (1.0 - k)
        return mask, k

    def _part_ids(self, seg_raw: np.ndarray) -> np.ndarray:
        """Map pybullet body ids (-1 = nothing) to part ids (-1 = unlabelled); bodies not built here -> -1."""
        lut = self._lut
        if len(lut) == 256 and seg_raw.max(initial=-1) < 255:
            # the common case: one byte lookup; -1 wraps to 255, whose entry is -1
            return cv2.LUT(seg_raw.astype(np.uint8), lut)
        ext = np.full(max(len(lut), int(seg_raw.max()) + 1), -1, np.int32)
        ext[: len(lut)] = lut
        return np.where(seg_raw >= 0, ext[np.maximum(seg_raw, 0)], -1).astype(np.int32)

    def _maybe_visible(self, camera: CameraParams, info: TurbineInfo) -> bool:
        """False when the turbine's bounding sphere lies fully outside the view frustum."""
        centre = info.base_xyz + [0.0, 0.0, 0.5 * info.hub_height_m]
        return sphere_in_view(camera, centre, 0.5 * info.hub_height_m + info.rotor_radius_m + 20.0)

    def _objects(self, camera: CameraParams) -> list[SceneObject]:
        """Amodal silhouettes of every object of every turbine in view (one scan-conversion pass)."""
        polygons: list[np.ndarray] = []
        groups: list[list[int]] = []
        meta: list[tuple[str, int, int | None, tuple[int, ...]]] = []
        for ti, info in enumerate(self.turbines):
            if not self._maybe_visible(camera, info):
                continue
            geo = self._turbine_geometry(ti)
            uv, depth = camera.project(geo.vertices)
            uv = uv.astype(np.float32)
            index: dict[str, list[int]] = {name: [] for name in geo.labelled}
            ranges, owner = geo.labelled_pieces
            bounds = ranges.reshape(-1)
            closest = np.minimum.reduceat(np.append(depth, np.inf), bounds)[::2]
            front = closest > camera.near  # pieces reaching closer than the near plane are dropped
            for (a, b), o in zip(ranges[front].tolist(), owner[front], strict=True):
                index[geo.labelled[o]].append(len(polygons))
                polygons.append(cv2.convexHull(uv[a:b])[:, 0, :])
            tower = ("tower", "tp") if "tp" in info.part_ids else ("tower",)
            for cat, blade, names in (
                ("rotor", None, ("hub", "blade0", "blade1", "blade2")),
                *[("blade", k, (f"blade{k}",)) for k in range(3)],
                ("tower", None, tower),
            ):
                groups.append([i for n in names for i in index[n]])
                meta.append((cat, ti, blade, tuple(info.part_ids[n] for n in names)))
        sils = rasterise_groups(camera, polygons, groups) if polygons else [None] * len(groups)
        out: list[SceneObject] = []
        for (cat, ti, blade, pids), sil in zip(meta, sils, strict=True):
            if sil is None or sil.px_in_frame == 0:
                continue
            out.append(SceneObject(cat, ti, blade, pids, sil.box, sil.px, sil.px_in_frame))
        return out
