"""Scene configuration: every randomised range of the procedural turbine scene.

All fields are frozen dataclass fields with a default and a one-line description (the
``doc`` metadata). Ranges are ``(min, max)`` pairs sampled uniformly unless stated. The
packaged ``default_scene.yaml`` is generated from these fields (:func:`default_yaml_text`)
and loads to exactly ``SceneConfig()``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from wtkit.config import check_range, check_value, from_mapping, load_yaml_mapping
from wtkit.errors import ConfigError

DEFAULT_SCENE_YAML = Path(__file__).with_name("default_scene.yaml")

REFERENCE_NAMES = ("nrel5mw", "iea3.4mw", "iea15mw")

Range = tuple[float, float]


def _f(default: Any, doc: str) -> Any:
    """A dataclass field with a default (tuples are immutable, so shared defaults are safe) and a doc."""
    return field(default=default, metadata={"doc": doc})


def _check_prob(name: str, value: float) -> None:
    check_value(name, value, 0.0, 1.0)


@dataclass(frozen=True)
class TurbineConfig:
    """Size, pose and paint of the main turbine (distractors reuse it with their own draws)."""

    reference_weights: tuple[float, float, float] = _f(
        (1.0, 1.0, 1.0), "relative probability of the NREL 5-MW, IEA 3.4-MW and IEA 15-MW reference turbines"
    )
    blend_prob: float = _f(
        0.5, "probability that the blade planform blends two references (else one reference)"
    )
    scale: Range = _f((0.85, 1.15), "uniform scale factor applied to all reference dimensions")
    hub_height_factor: Range = _f(
        (0.92, 1.12), "extra factor on the tower height (hub height / rotor diameter varies)"
    )
    precone_deg: Range = _f((2.5, 4.0), "blade precone, tips upwind (degrees)")
    tilt_deg: Range = _f((5.0, 6.0), "shaft tilt, rotor nose up (degrees)")
    pitch_deg: Range = _f((-2.0, 12.0), "blade pitch (degrees; 0 = operating, larger = towards feather)")
    feather_prob: float = _f(
        0.1, "probability that the blades are feathered (pitch 80-90 degrees, parked rotor)"
    )
    azimuth_deg: Range = _f(
        (0.0, 120.0), "rotor azimuth of blade 0 (degrees; three-fold symmetry makes [0, 120) complete)"
    )
    white_prob: float = _f(0.3, "probability of a white paint (RAL 9010/9016) instead of light grey RAL 7035")
    colour_jitter: float = _f(0.05, "relative per-channel jitter of the paint colour")
    offshore_tp_height_m: Range = _f(
        (12.0, 18.0), "height of the yellow RAL 1023 transition piece above sea level (m)"
    )

    def __post_init__(self) -> None:
        if any(w < 0 for w in self.reference_weights) or sum(self.reference_weights) <= 0:
            raise ConfigError(
                f"turbine.reference_weights: {list(self.reference_weights)} "
                "(expected 3 non-negative weights, not all 0)"
            )
        _check_prob("turbine.blend_prob", self.blend_prob)
        check_range("turbine.scale", self.scale, 0.1, 10.0)
        check_range("turbine.hub_height_factor", self.hub_height_factor, 0.5, 2.0)
        check_range("turbine.precone_deg", self.precone_deg, -10.0, 10.0)
        check_range("turbine.tilt_deg", self.tilt_deg, -10.0, 15.0)
        check_range("turbine.pitch_deg", self.pitch_deg, -10.0, 90.0)
        _check_prob("turbine.feather_prob", self.feather_prob)
        check_range("turbine.azimuth_deg", self.azimuth_deg, -360.0, 360.0)
        _check_prob("turbine.white_prob", self.white_prob)
        check_value("turbine.colour_jitter", self.colour_jitter, 0.0, 0.5)
        check_range("turbine.offshore_tp_height_m", self.offshore_tp_height_m, 0.0, 40.0)


@dataclass(frozen=True)
class CameraConfig:
    """Camera placement relative to the main turbine's hub."""

    fov_deg: Range = _f((40.0, 90.0), "vertical field of view (degrees)")
    rotor_px: Range = _f(
        (40.0, 600.0), "target apparent rotor diameter (pixels at the rendered size); sets the distance"
    )
    log_uniform_size: bool = _f(
        True, "sample rotor_px log-uniformly (more small, far turbines) instead of uniformly"
    )
    view_yaw_deg: Range = _f(
        (-180.0, 180.0), "camera direction relative to the rotor axis (0 = in front, +-90 = side, 180 = rear)"
    )
    elevation_deg: Range = _f(
        (-15.0, 35.0), "camera elevation seen from the hub (degrees; < 0 looks up at the rotor)"
    )
    target_jitter: Range = _f(
        (0.0, 0.8),
        "look-at offset from the hub as a fraction of the rotor radius (off-centre/truncated rotors)",
    )
    tower_look_prob: float = _f(0.2, "probability that the look-at point is moved down the tower")
    background_prob: float = _f(
        0.03,
        "probability of a background image: the camera turns away from every turbine (no labels)",
    )
    roll_deg: Range = _f((-4.0, 4.0), "camera roll jitter (degrees)")
    min_height_m: float = _f(2.0, "lowest camera height above ground or sea (m)")
    max_height_m: float = _f(
        450.0, "highest camera height above ground or sea (m); far cameras get a flatter elevation"
    )
    min_distance_m: float = _f(20.0, "closest camera distance to the hub (m)")
    blade_closeup_prob: float = _f(
        0.0, "probability of a blade close-up: the camera a few metres from a point on one blade"
    )
    blade_closeup_distance_m: Range = _f((4.0, 30.0), "blade close-up: camera distance to the blade point (m)")
    blade_closeup_span: Range = _f(
        (0.2, 1.0), "blade close-up: the point's distance from the hub as a fraction of the rotor radius"
    )
    near_m: float = _f(0.5, "near clip plane (m)")
    far_m: float = _f(
        5000.0, "far clip plane for the rendered bodies (m); ground and sky extend to the horizon"
    )

    def __post_init__(self) -> None:
        check_range("camera.fov_deg", self.fov_deg, 5.0, 150.0)
        check_range("camera.rotor_px", self.rotor_px, 1.0, None)
        check_range("camera.view_yaw_deg", self.view_yaw_deg, -360.0, 360.0)
        check_range("camera.elevation_deg", self.elevation_deg, -80.0, 80.0)
        check_range("camera.target_jitter", self.target_jitter, 0.0, 5.0)
        _check_prob("camera.tower_look_prob", self.tower_look_prob)
        _check_prob("camera.background_prob", self.background_prob)
        _check_prob("camera.blade_closeup_prob", self.blade_closeup_prob)
        check_range("camera.blade_closeup_distance_m", self.blade_closeup_distance_m, 1.0, None)
        check_range("camera.blade_closeup_span", self.blade_closeup_span, 0.0, 1.0)
        check_range("camera.roll_deg", self.roll_deg, -180.0, 180.0)
        check_value("camera.min_height_m", self.min_height_m, 0.0)
        if self.max_height_m < self.min_height_m:
            raise ConfigError(
                f"camera.max_height_m: {self.max_height_m:g} "
                f"(expected >= camera.min_height_m = {self.min_height_m:g})"
            )
        check_value("camera.min_distance_m", self.min_distance_m, 0.0)
        if self.near_m <= 0:
            raise ConfigError(f"camera.near_m: {self.near_m:g} (expected a distance > 0 m)")
        if self.far_m <= self.near_m:
            raise ConfigError(
                f"camera.far_m: {self.far_m:g} (expected a distance > camera.near_m = {self.near_m:g})"
            )


@dataclass(frozen=True)
class LightConfig:
    """Sun and ambient light (pybullet TinyRenderer lighting)."""

    sun_elevation_deg: Range = _f((12.0, 70.0), "sun elevation for clear/cloudy skies (degrees)")
    dusk_sun_elevation_deg: Range = _f((2.0, 10.0), "sun elevation for dusk skies (degrees)")
    ambient: Range = _f((0.45, 0.7), "ambient coefficient (0-1)")
    diffuse: Range = _f((0.3, 0.6), "diffuse coefficient for a direct sun (overcast skies use a third of it)")
    specular: Range = _f((0.0, 0.08), "specular coefficient (matt paint: small)")
    colour_temperature_k: Range = _f(
        (4500.0, 7000.0), "sun colour temperature for clear/cloudy skies (K); dusk is 2500-3500 K"
    )
    shadow_prob: float = _f(
        0.1, "probability of pybullet shadows on the turbine itself (up to 4x render time)"
    )
    ground_shadows: bool = _f(
        True, "draw the turbines' shadows on the ground and sea (cheap; not under overcast)"
    )

    def __post_init__(self) -> None:
        check_range("light.sun_elevation_deg", self.sun_elevation_deg, -10.0, 90.0)
        check_range("light.dusk_sun_elevation_deg", self.dusk_sun_elevation_deg, -10.0, 90.0)
        check_range("light.ambient", self.ambient, 0.0, 1.0)
        check_range("light.diffuse", self.diffuse, 0.0, 1.0)
        check_range("light.specular", self.specular, 0.0, 1.0)
        check_range("light.colour_temperature_k", self.colour_temperature_k, 1000.0, 20000.0)
        _check_prob("light.shadow_prob", self.shadow_prob)


@dataclass(frozen=True)
class SkyConfig:
    """Procedural sky panoramas (built once per Simulator) composited through the mask."""

    kind_weights: tuple[float, float, float, float] = _f(
        (0.3, 0.25, 0.15, 0.3), "relative probability of clear, overcast, dusk and cloudy skies"
    )
    bank_size: int = _f(6, "panoramas per sky kind in the preloaded bank")
    bank_seed: int = _f(
        0, "seed of the sky and ground texture banks (fixed: the bank is part of the renderer)"
    )

    def __post_init__(self) -> None:
        if any(w < 0 for w in self.kind_weights) or sum(self.kind_weights) <= 0:
            raise ConfigError(
                f"sky.kind_weights: {list(self.kind_weights)} (expected 4 non-negative weights, not all 0)"
            )
        if not 1 <= self.bank_size <= 64:
            raise ConfigError(f"sky.bank_size: {self.bank_size} (expected an integer in [1, 64])")


@dataclass(frozen=True)
class EnvironmentConfig:
    """Ground or sea below the turbines, and the atmosphere."""

    offshore_prob: float = _f(
        0.5, "probability of an offshore scene (sea, yellow transition piece); else onshore terrain"
    )
    visibility_km: Range = _f(
        (6.0, 60.0), "meteorological visibility (km); haze extinction = 3.912 / visibility"
    )
    haze_log_uniform: bool = _f(True, "sample the visibility log-uniformly")
    ground_detail: Range = _f(
        (0.0, 0.0), "contrast of the fine land detail (scrub, stones, soil at full resolution); 0 = none"
    )
    dry_land: Range = _f(
        (0.0, 0.0), "how far the land's colours turn from green fields to dry soil and scrub (0 = none, 1 = fully)"
    )

    def __post_init__(self) -> None:
        _check_prob("environment.offshore_prob", self.offshore_prob)
        check_range("environment.visibility_km", self.visibility_km, 0.05, None)
        check_range("environment.ground_detail", self.ground_detail, 0.0, 1.5)
        check_range("environment.dry_land", self.dry_land, 0.0, 1.0)


@dataclass(frozen=True)
class DistractorConfig:
    """Other turbines of the wind farm: background distractors and foreground occluders (labelled too)."""

    count: tuple[int, int] = _f((0, 5), "number of other turbines (inclusive integer range)")
    distance_factor: Range = _f(
        (1.3, 8.0),
        "distance from the camera as a multiple of the main turbine's camera distance (background)",
    )
    occluder_prob: float = _f(
        0.15, "probability that one extra turbine stands between the camera and the main turbine"
    )
    same_model_prob: float = _f(
        0.8, "probability that the farm's turbines share the main turbine's dimensions"
    )
    spacing_rotor_diameters: float = _f(3.0, "minimum ground distance between turbines in rotor diameters")
    yaw_jitter_deg: float = _f(8.0, "yaw spread around the main turbine's yaw (the farm faces the same wind)")
    collision_shapes: bool = _f(
        False, "give distractors collision shapes too (the main turbine always has them; costs ~3 ms each)"
    )

    def __post_init__(self) -> None:
        if self.count[0] < 0 or self.count[0] > self.count[1]:
            raise ConfigError(
                f"distractors.count: {list(self.count)} (expected [min, max] integers with 0 <= min <= max)"
            )
        check_range("distractors.distance_factor", self.distance_factor, 0.0, None)
        _check_prob("distractors.occluder_prob", self.occluder_prob)
        _check_prob("distractors.same_model_prob", self.same_model_prob)
        check_value("distractors.spacing_rotor_diameters", self.spacing_rotor_diameters, 0.0)
        check_value("distractors.yaw_jitter_deg", self.yaw_jitter_deg, 0.0, 180.0)


@dataclass(frozen=True)
class PylonConfig:
    """Electricity pylons and power lines: unlabelled distractors (onshore only), see docs/scene.md."""

    prob: float = _f(0.0, "probability that a power line on lattice pylons crosses the scene")
    count: tuple[int, int] = _f((2, 6), "pylons along the line (inclusive integer range)")
    height_m: Range = _f((25.0, 60.0), "pylon height (m)")
    span_m: Range = _f((150.0, 400.0), "distance between neighbouring pylons (m)")
    distance_m: Range = _f(
        (60.0, 1500.0), "ground distance from the camera to the middle of the line (m, log-uniform)"
    )
    sag: Range = _f((0.02, 0.05), "conductor sag at mid-span as a fraction of the span")

    def __post_init__(self) -> None:
        _check_prob("pylons.prob", self.prob)
        if self.count[0] < 2 or self.count[0] > self.count[1]:
            raise ConfigError(
                f"pylons.count: {list(self.count)} (expected [min, max] integers with 2 <= min <= max)"
            )
        check_range("pylons.height_m", self.height_m, 5.0, 200.0)
        check_range("pylons.span_m", self.span_m, 20.0, 2000.0)
        check_range("pylons.distance_m", self.distance_m, 1.0, None)
        check_range("pylons.sag", self.sag, 0.0, 0.2)


@dataclass(frozen=True)
class EffectsConfig:
    """Sensor effects applied with albumentations after haze (probabilities and strengths)."""

    enabled: bool = _f(True, "apply the sensor effects at all")
    motion_blur_prob: float = _f(0.15, "probability of motion blur")
    motion_blur_px: tuple[int, int] = _f((3, 9), "motion-blur kernel size range (odd pixels)")
    defocus_prob: float = _f(0.03, "probability of defocus blur (~8 ms)")
    defocus_radius_px: tuple[int, int] = _f((1, 3), "defocus disc radius range (pixels)")
    iso_noise_prob: float = _f(0.02, "probability of ISO sensor noise (colour + luminance; ~19 ms)")
    iso_noise_intensity: Range = _f((0.03, 0.15), "ISO noise intensity range")
    gauss_noise_prob: float = _f(
        0.2, "probability of Gaussian sensor noise (2-pixel grain, a window of a precomputed bank)"
    )
    gauss_noise_std: Range = _f((0.01, 0.04), "Gaussian noise standard deviation (fraction of 255)")
    colour_jitter_prob: float = _f(0.2, "probability of brightness/contrast/saturation/hue jitter (~2 ms)")
    brightness: float = _f(0.15, "brightness jitter (+-fraction)")
    contrast: float = _f(0.15, "contrast jitter (+-fraction)")
    saturation: float = _f(0.2, "saturation jitter (+-fraction)")
    hue: float = _f(0.02, "hue jitter (+-fraction of the hue circle)")
    jpeg_prob: float = _f(0.2, "probability of a JPEG compression round trip (~1.6 ms)")
    jpeg_quality: tuple[int, int] = _f((50, 95), "JPEG quality range")
    auto_exposure_prob: float = _f(
        0.0, "probability of the camera's automatic exposure: the image scaled to a drawn mean luminance"
    )
    exposure_target: Range = _f((0.37, 0.45), "auto exposure: target mean luminance (0-1)")
    tone_contrast: Range = _f((1.0, 1.0), "auto exposure: contrast gain of the tone curve about the target")

    def __post_init__(self) -> None:
        for name in (
            "motion_blur_prob",
            "defocus_prob",
            "iso_noise_prob",
            "gauss_noise_prob",
            "colour_jitter_prob",
            "jpeg_prob",
            "auto_exposure_prob",
        ):
            _check_prob(f"effects.{name}", getattr(self, name))
        check_range("effects.motion_blur_px", self.motion_blur_px, 3, 101)
        check_range("effects.defocus_radius_px", self.defocus_radius_px, 1, 50)
        check_range("effects.iso_noise_intensity", self.iso_noise_intensity, 0.0, 2.0)
        check_range("effects.gauss_noise_std", self.gauss_noise_std, 0.0, 1.0)
        for name in ("brightness", "contrast", "saturation"):
            check_value(f"effects.{name}", getattr(self, name), 0.0, 1.0)
        check_value("effects.hue", self.hue, 0.0, 0.5)
        check_range("effects.jpeg_quality", self.jpeg_quality, 1, 100)
        check_range("effects.exposure_target", self.exposure_target, 0.05, 0.95)
        check_range("effects.tone_contrast", self.tone_contrast, 0.25, 4.0)


@dataclass(frozen=True)
class SceneConfig:
    """All randomisation ranges of one synthetic turbine image (sections map onto YAML mappings)."""

    turbine: TurbineConfig = field(default_factory=TurbineConfig, metadata={"doc": "main turbine"})
    camera: CameraConfig = field(default_factory=CameraConfig, metadata={"doc": "camera placement"})
    light: LightConfig = field(default_factory=LightConfig, metadata={"doc": "sun and ambient light"})
    sky: SkyConfig = field(default_factory=SkyConfig, metadata={"doc": "sky bank"})
    environment: EnvironmentConfig = field(
        default_factory=EnvironmentConfig, metadata={"doc": "ground, sea, haze"}
    )
    distractors: DistractorConfig = field(
        default_factory=DistractorConfig, metadata={"doc": "other turbines"}
    )
    pylons: PylonConfig = field(default_factory=PylonConfig, metadata={"doc": "power lines (distractors)"})
    effects: EffectsConfig = field(default_factory=EffectsConfig, metadata={"doc": "sensor effects"})


def load_scene_config(
    path: str | Path | None = None, overrides: Mapping[str, Any] | None = None
) -> SceneConfig:
    """Load a scene config from YAML (``None``: the packaged default) with optional overrides.

    Args:
        path: YAML file holding a mapping of sections (``camera: {fov_deg: [40, 90]}``); missing
            keys keep their defaults.
        overrides: extra values merged over the file, either nested (``{"camera": {"fov_deg": ...}}``)
            or dotted (``{"camera.fov_deg": ...}``).

    Raises:
        ConfigError: unknown key, wrong type or invalid range, naming the field.
    """
    mapping = load_yaml_mapping(path if path is not None else DEFAULT_SCENE_YAML)
    for key, value in (overrides or {}).items():
        _merge(mapping, key.split("."), value)
    return from_mapping(SceneConfig, mapping)


def _merge(mapping: dict[str, Any], keys: list[str], value: Any) -> None:
    head, rest = keys[0], keys[1:]
    if not rest:
        if isinstance(value, Mapping) and isinstance(mapping.get(head), Mapping):
            merged = dict(mapping[head])
            for k, v in value.items():
                _merge(merged, k.split("."), v)
            mapping[head] = merged
        else:
            mapping[head] = value
        return
    sub = mapping.get(head)
    sub = dict(sub) if isinstance(sub, Mapping) else {}
    _merge(sub, rest, value)
    mapping[head] = sub


def iter_fields(cls: type = SceneConfig, prefix: str = "") -> Iterator[tuple[str, Any, str]]:
    """Yield ``(dotted name, default, doc)`` for every leaf field of a config dataclass."""
    default = cls()
    for f in dataclasses.fields(cls):
        value = getattr(default, f.name)
        if dataclasses.is_dataclass(value):
            yield from iter_fields(type(value), f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}", value, f.metadata.get("doc", "")


def _yaml_value(value: Any) -> str:
    plain = list(value) if isinstance(value, tuple) else value
    return yaml.safe_dump(plain, default_flow_style=True).strip().removesuffix("...").strip()


def default_yaml_text() -> str:
    """The commented default YAML (the packaged ``default_scene.yaml`` is this text)."""
    lines = [
        "# wtkit scene configuration: randomisation ranges of the procedural turbine scene.",
        "# Ranges are [min, max], sampled uniformly unless stated. See docs/scene.md.",
    ]
    for f in dataclasses.fields(SceneConfig):
        section = getattr(SceneConfig(), f.name)
        lines += ["", f"{f.name}:  # {f.metadata['doc']}"]
        for sf in dataclasses.fields(section):
            lines.append(f"  # {sf.metadata['doc']}")
            lines.append(f"  {sf.name}: {_yaml_value(getattr(section, sf.name))}")
    return "\n".join(lines) + "\n"
