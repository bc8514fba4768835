"""The thresholds of the instance separation (:class:`SeparationConfig`)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SeparationConfig:
    """Thresholds of the instance separation (pixels of 1920x1080 photographs unless stated)."""

    blade_value: int = 1
    """Mask value of blade pixels."""
    tower_value: int = 2
    """Mask value of tower pixels (tower, nacelle and hub)."""
    min_pixels: int = 20
    """Blade or tower-class components smaller than this are ignored (mask noise)."""
    tower_aspect: float = 2.5
    """A track is a tower when its height is at least this many times its median width."""
    tower_aspect_cut: float = 1.2
    """The same for a track that leaves the image at its bottom edge."""
    min_tower_rows: int = 8
    """Fewest rows of a tower."""
    head_ratio: float = 1.5
    """A row run wider than this times the tower's running width ends the tower (the nacelle)."""
    ray_gap: int = 6
    """Longest gap (px) a hub's ray may cross inside the mask; the hub radius raises it."""
    arm_gap_deg: float = 3.0
    """Empty sector (degrees) that separates two blades of one rotor."""
    fan_deg: float = 70.0
    """An arm wider than this (degrees) is a fan: a hub looking at a blade from its side."""
    min_reached: float = 0.25
    """A blade component joins hubs when at least this fraction of it is reached by their rays."""
