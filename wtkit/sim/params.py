"""Sampled scene parameters: every random choice of one image, as frozen dataclasses.

:func:`~wtkit.sim.sampling.sample_scene` draws them from one numpy Generator (this module draws
one turbine, :func:`sample_turbine`); rendering is a pure function of the :class:`SceneParams`.
World frame: z up, metres, main turbine's tower base at the origin, sea level / ground at z=0.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wtkit.sim.camera import CameraParams
from wtkit.sim.config import REFERENCE_NAMES, TurbineConfig
from wtkit.sim.pylons import PylonParams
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
    dryness: float = 0.0  # land colours turned towards dry soil and scrub (wtkit.sim.background.dry_land)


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
    pylons: PylonParams | None = None  # a power line crossing the scene (unlabelled)
    ground_detail: float = 0.0  # contrast of the fine land detail (wtkit.sim.terrain)

    @property
    def turbines(self) -> tuple[TurbineParams, ...]:
        """Main turbine first, then the distractors."""
        return (self.turbine, *self.distractors)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of floats, ints, strings, bools and lists (fields in declaration order).

        ``pylons``, ``ground_detail`` and ``ground.dryness`` are left out when the scene has none of
        them (the form scenes had before they existed).
        """
        d = _plain(self)
        if self.ground.dryness == 0.0:
            del d["ground"]["dryness"]
        if self.pylons is None:
            del d["pylons"]
        if self.ground_detail == 0.0:
            del d["ground_detail"]
        return d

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
            pylons=make(PylonParams, data["pylons"]) if data.get("pylons") else None,
            ground_detail=float(data.get("ground_detail", 0.0)),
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


def uniform(rng: np.random.Generator, r: tuple[float, float]) -> float:
    return float(rng.uniform(r[0], r[1])) if r[1] > r[0] else float(r[0])


def log_uniform(rng: np.random.Generator, r: tuple[float, float]) -> float:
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
    scale = uniform(rng, cfg.scale)
    hh = uniform(rng, cfg.hub_height_factor)
    feather = rng.random() < cfg.feather_prob
    pitch = float(rng.uniform(80.0, 90.0)) if feather else uniform(rng, cfg.pitch_deg)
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
    tp = uniform(rng, cfg.offshore_tp_height_m) if offshore else 0.0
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
        tilt_deg=uniform(rng, cfg.tilt_deg),
        precone_deg=uniform(rng, cfg.precone_deg),
        pitch_deg=pitch,
        azimuth_deg=uniform(rng, cfg.azimuth_deg),
        colour=colour,
        tp_height_m=tp,
    )


def hub_position(t: TurbineParams) -> np.ndarray:
    """Rotor apex in world coordinates (m)."""
    yaw = math.radians(t.yaw_deg)
    return np.asarray(t.base_xyz) + np.array(
        [t.overhang_m * math.cos(yaw), t.overhang_m * math.sin(yaw), t.hub_height_m]
    )
