"""The frozen configuration of a generated dataset, and parsers for its command-line spellings.

A dataset is fully described by :class:`GenConfig`: generation options (count, seed, resolution,
splits, label filters, file formats) plus the scene ranges (:class:`wtkit.sim.SceneConfig`) in its
``scene`` field. ``DIR/config.yaml`` holds it resolved, and any such file can be passed back with
``--config``. A ``--config`` file may be either

* a gen-data file: generation keys at the top level and the scene ranges under ``scene:``
  (the form of ``DIR/config.yaml``), or
* a scene-ranges file: only scene keys at the top level (the form of the package's default scene
  YAML, ``wtkit.sim.DEFAULT_SCENE_YAML``).

A file is read as a scene-ranges file when none of its top-level keys is a generation key.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from wtkit.config import check_value, dump_yaml, from_mapping, load_yaml_mapping, to_mapping
from wtkit.errors import ConfigError
from wtkit.sim import SceneConfig, load_scene_config

MAX_IMAGES = 10_000_000
"""The most images one dataset holds (its per-image split table and task list stay below ~1 GiB)."""


def _default_scene() -> SceneConfig:
    return load_scene_config(None)


@dataclass(frozen=True)
class GenConfig:
    """Everything that determines the bytes of a generated dataset."""

    num_images: int = 100
    """Total number of images (over all splits and shards)."""
    seed: int = 0
    """Global seed; image ``i`` draws all its randomness from ``default_rng([seed, i])``."""
    resolution: tuple[int, int] = (640, 480)
    """Image ``(width, height)`` in pixels."""
    splits: tuple[float, float, float] = (0.8, 0.1, 0.1)
    """Fractions of images in ``train``, ``val``, ``test`` (non-negative, summing to 1)."""
    image_format: Literal["jpg", "png"] = "jpg"
    """Image file format."""
    jpeg_quality: int = 95
    """JPEG quality 1..100 (``jpg`` only)."""
    min_pixels: int = 20
    """An instance with fewer visible pixels than this gets no label."""
    min_box_side: int = 2
    """An instance whose visible box is narrower or lower than this (pixels) gets no label."""
    min_visibility: float = 0.0
    """An instance whose visible fraction of its full silhouette is below this gets no label."""
    save_depth: bool = False
    """Also write ``depth/<split>/<stem>.png``: planar depth, uint16 centimetres, 0 = no surface."""
    save_masks: bool = False
    """Also write ``masks/<split>/<stem>.png``: uint16 part id + 1 per pixel, 0 = nothing."""
    scene: SceneConfig = field(default_factory=_default_scene)
    """Scene ranges (turbines, camera, light, background); see docs/scene.md."""

    def __post_init__(self) -> None:
        check_value("num_images", self.num_images, lo=1)
        if self.num_images > MAX_IMAGES:
            raise ConfigError(
                f"num_images: {self.num_images} is more than the {MAX_IMAGES} images a dataset may hold "
                "(make several datasets)"
            )
        check_value("seed", self.seed, lo=0)
        w, h = self.resolution
        if not (16 <= w <= 8192 and 16 <= h <= 8192):
            raise ConfigError(f"resolution: expected width and height in 16..8192 pixels, got {w}x{h}")
        if len(self.splits) != 3 or any(f < 0 for f in self.splits) or not math.isclose(sum(self.splits), 1.0):
            raise ConfigError(
                "splits: expected 3 non-negative fractions (train, val, test) summing to 1, "
                f"got {', '.join(f'{f:g}' for f in self.splits)}"
            )
        check_value("jpeg_quality", self.jpeg_quality, lo=1, hi=100)
        check_value("min_pixels", self.min_pixels, lo=1)
        check_value("min_box_side", self.min_box_side, lo=1)
        check_value("min_visibility", self.min_visibility, lo=0.0, hi=1.0)

    @property
    def width(self) -> int:
        """Image width in pixels."""
        return self.resolution[0]

    @property
    def height(self) -> int:
        """Image height in pixels."""
        return self.resolution[1]

    @property
    def image_suffix(self) -> str:
        """Image file suffix with the dot (``.jpg`` or ``.png``)."""
        return f".{self.image_format}"


GEN_KEYS: frozenset[str] = frozenset(f.name for f in dataclasses.fields(GenConfig))


def load_gen_config(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None) -> GenConfig:
    """Build a :class:`GenConfig` from an optional YAML file and overrides (e.g. command-line flags).

    Args:
        path: a gen-data YAML (``DIR/config.yaml`` form) or a scene-ranges YAML; ``None`` for defaults.
        overrides: generation fields that replace the file's values (``None`` values are ignored).

    Raises:
        ConfigError: naming the file (when the problem is in it) and the field.
    """
    mapping = load_yaml_mapping(path) if path is not None else {}
    where = f"{path}: " if path is not None else ""
    if mapping and not mapping.keys() & GEN_KEYS:
        try:
            scene = load_scene_config(path)
        except ConfigError as exc:
            raise ConfigError(f"{where}{exc}") from None
        mapping = {}
    else:
        scene_map = mapping.pop("scene", None) or {}
        if not isinstance(scene_map, Mapping):
            raise ConfigError(f"{where}scene: expected a mapping of scene keys, got {scene_map!r}")
        try:
            scene = load_scene_config(None, overrides=dict(scene_map))
        except ConfigError as exc:
            raise ConfigError(f"{where}scene.{exc}") from None
    try:
        base = from_mapping(GenConfig, {**mapping, "scene": scene})
    except ConfigError as exc:
        raise ConfigError(f"{where}{exc}") from None
    changes = {k: v for k, v in (overrides or {}).items() if v is not None}
    if not changes:
        return base
    unknown = sorted(set(changes) - GEN_KEYS)
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown config key (expected one of: {', '.join(sorted(GEN_KEYS))})")
    return from_mapping(GenConfig, {**{k: getattr(base, k) for k in GEN_KEYS}, **changes})


def config_yaml(cfg: GenConfig) -> str:
    """The text of ``DIR/config.yaml``: the resolved config, loadable by :func:`load_gen_config`."""
    header = "# wtkit gen-data configuration (resolved). Pass it back with --config to regenerate.\n"
    return header + dump_yaml(cfg)


def first_difference(a: Any, b: Any, prefix: str = "") -> tuple[str, Any, Any] | None:
    """The first field (dotted path) where two configs differ, with both values; ``None`` if equal."""
    ma = to_mapping(a) if dataclasses.is_dataclass(a) else a
    mb = to_mapping(b) if dataclasses.is_dataclass(b) else b
    if isinstance(ma, dict) and isinstance(mb, dict):
        for key in list(ma) + [k for k in mb if k not in ma]:
            diff = first_difference(ma.get(key), mb.get(key), f"{prefix}{key}.")
            if diff is not None:
                return diff
        return None
    return None if ma == mb else (prefix.rstrip("."), ma, mb)


def parse_resolution(text: str) -> tuple[int, int]:
    """``"640x480"`` → ``(640, 480)``; a :class:`ConfigError` naming ``--resolution`` otherwise."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise ConfigError(f"--resolution: expected WIDTHxHEIGHT like 640x480, got {text!r}")
    return int(parts[0]), int(parts[1])


def parse_splits(text: str) -> tuple[float, float, float]:
    """``"0.8,0.1,0.1"`` → ``(0.8, 0.1, 0.1)``: 3 non-negative numbers summing to 1."""
    expected = f"--splits: expected 3 non-negative numbers (train,val,test) summing to 1 like 0.8,0.1,0.1, got {text!r}"
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(expected) from None
    if len(values) != 3 or any(not math.isfinite(v) or v < 0 for v in values) or not math.isclose(sum(values), 1.0):
        raise ConfigError(expected)
    return values  # type: ignore[return-value]


def parse_shard(text: str) -> tuple[int, int]:
    """``"I/N"`` → ``(I, N)`` with ``0 <= I < N``; a :class:`ConfigError` naming ``--shard`` otherwise."""
    parts = text.split("/")
    if len(parts) == 2 and all(p.strip().isdigit() for p in parts):
        i, n = int(parts[0]), int(parts[1])
        if 0 <= i < n:
            return i, n
    raise ConfigError(f"--shard: expected I/N with 0 <= I < N like 0/4, got {text!r}")
