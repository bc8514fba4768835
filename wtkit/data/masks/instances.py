"""The whole separation: one semantic mask in, rotor, blade and tower instances with their boxes
out (:func:`separate_instances`).

Towers (:mod:`~wtkit.data.masks.towers`), then hubs (:mod:`~wtkit.data.masks.hubs`), then blade
pixels to hubs (:mod:`~wtkit.data.masks.blades`); each hub's pixels are one rotor split into
blades by angle (:mod:`~wtkit.data.masks.arms`), the unclaimed blade pixels are orphan rotors
(:mod:`~wtkit.data.masks.orphans`). A rotor's box is its blades' pixels and its hub's disc; a
tower's box stops under a hub that sits on its top rows (front views).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from wtkit.data.labels import Box
from wtkit.data.masks.arms import split_arms
from wtkit.data.masks.blades import assign_blades
from wtkit.data.masks.config import SeparationConfig
from wtkit.data.masks.hubs import Hub, find_hubs
from wtkit.data.masks.orphans import orphan_groups
from wtkit.data.masks.pixels import box_of, components, union
from wtkit.data.masks.rays import angles
from wtkit.data.masks.towers import Tower, find_towers

ROTOR, BLADE, TOWER = 0, 1, 2
CLASS_NAMES: tuple[str, str, str] = ("rotor", "blade", "tower")


@dataclass(frozen=True)
class Instance:
    """One labelled object.

    Attributes:
        class_id: 0 rotor, 1 blade, 2 tower.
        box: half-open pixel box ``(x1, y1, x2, y2)``.
        pixels: mask pixels of the object (for a rotor, its blade pixels).
        turbine: turbine index within the image; the rotor, blades and tower of one turbine
            share it (as far as the mask tells).
        blade: blade index within its rotor (blades only).
        source: how it was found: ``hub`` (blades assigned to a hub), ``orphan`` (no hub
            reaches it) or ``tower``.
    """

    class_id: int
    box: Box
    pixels: int
    turbine: int
    blade: int | None = None
    source: str = "hub"


@dataclass(frozen=True)
class MaskInstances:
    """Result of :func:`separate_instances`.

    Attributes:
        instances: rotor, blade and tower instances, grouped by turbine.
        hubs: the hubs found (with or without blades).
        towers: box of every tower (index = ``Hub.tower``).
        blade_owner: int32 (H, W): per blade pixel the index of its rotor in ``rotors`` order
            (-1 elsewhere); for pictures and tests.
    """

    instances: tuple[Instance, ...]
    hubs: tuple[Hub, ...]
    towers: tuple[Box, ...]
    blade_owner: np.ndarray = field(repr=False)

    def boxes(self, class_id: int) -> list[Box]:
        """The boxes of one class, in instance order."""
        return [i.box for i in self.instances if i.class_id == class_id]


@dataclass
class _Turbines:
    """Instances collected turbine by turbine: turbine and rotor numbers in order of creation."""

    rotor_owner: np.ndarray
    instances: list[Instance] = field(default_factory=list)
    count: int = 0
    rotors: int = 0

    def new(self) -> int:
        """A new turbine index."""
        self.count += 1
        return self.count - 1

    def add_rotor(self, ys: np.ndarray, xs: np.ndarray, box: Box, blades: list[tuple[Box, int]], source: str) -> int:
        """Add a new turbine's rotor (pixels ``ys, xs``) and its blades ``(box, pixels)``; returns the turbine."""
        turbine = self.new()
        self.instances.append(Instance(ROTOR, box, int(ys.size), turbine, None, source))
        for bi, (bbox, px) in enumerate(blades):
            self.instances.append(Instance(BLADE, bbox, px, turbine, bi, source))
        self.rotor_owner[ys, xs] = self.rotors
        self.rotors += 1
        return turbine


def separate_instances(mask: np.ndarray, cfg: SeparationConfig | None = None) -> MaskInstances:
    """Rotor, blade and tower instances of one semantic mask.

    Args:
        mask: integer array (H, W): ``cfg.blade_value`` blade, ``cfg.tower_value`` tower (nacelle
            and hub included), anything else background.
        cfg: thresholds (defaults: :class:`SeparationConfig`).

    Returns:
        The instances, the hubs and towers found, and the blade pixels' owners.
    """
    cfg = cfg or SeparationConfig()
    if mask.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {mask.shape}")
    blade_all = mask == cfg.blade_value
    tower_all = mask == cfg.tower_value
    _, blade_comps = components(blade_all, cfg.min_pixels)
    blade = np.zeros(mask.shape, bool)
    for _k, ys, xs in blade_comps:
        blade[ys, xs] = True
    # rays travel in the blade-or-tower mask with its painting seams (1-2 px) closed
    filled = cv2.morphologyEx((blade_all | tower_all).astype(np.uint8), cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)) > 0
    towers, head = find_towers(tower_all, filled, cfg)
    blade_labels, _ = components(blade, 1)
    hubs = find_hubs(head, towers, blade, blade_labels, filled, cfg)
    owner = assign_blades(blade, filled, hubs, cfg)

    out = _Turbines(np.full(mask.shape, -1, np.int32))
    turbine_of_tower: dict[int, int] = {}
    for k, hub in enumerate(hubs):
        ys, xs = np.nonzero(owner == k)
        if ys.size < cfg.min_pixels:
            continue
        box, blades = _hub_rotor(hub, ys, xs, blade_labels, mask.shape, cfg)
        turbine = out.add_rotor(ys, xs, box, blades, "hub")
        if hub.tower is not None:
            turbine_of_tower.setdefault(hub.tower, turbine)
    for ys, xs in orphan_groups(blade & (owner < 0), filled, cfg):
        box = box_of(ys, xs)
        out.add_rotor(ys, xs, box, [(box, int(ys.size))], "orphan")
    for ti, t in enumerate(towers):
        if t.pixels < cfg.min_pixels:
            continue
        turbine = turbine_of_tower.get(ti)
        if turbine is None:
            turbine = out.new()
        out.instances.append(Instance(TOWER, _tower_box(t, ti, hubs), t.pixels, turbine, None, "tower"))
    instances = sorted(out.instances, key=lambda i: (i.turbine, i.class_id, -1 if i.blade is None else i.blade))
    return MaskInstances(tuple(instances), tuple(hubs), tuple(t.box for t in towers), out.rotor_owner)


def _hub_rotor(
    hub: Hub, ys: np.ndarray, xs: np.ndarray, blade_labels: np.ndarray, shape: tuple[int, ...], cfg: SeparationConfig
) -> tuple[Box, list[tuple[Box, int]]]:
    """The box of a hub's rotor (its pixels ``ys, xs`` and the hub's disc, clipped to the image)
    and its blades ``(box, pixels)`` (arms of at least ``min_pixels``)."""
    r, theta = angles(xs, ys, hub)
    arm = split_arms(theta, r, blade_labels[ys, xs], hub.radius, cfg)
    blades = []
    for a in np.unique(arm):
        sel = arm == a
        if sel.sum() < cfg.min_pixels:
            continue
        blades.append((box_of(ys[sel], xs[sel]), int(sel.sum())))
    hr = hub.radius
    hub_box = (
        max(0, int(math.floor(hub.x - hr))),
        max(0, int(math.floor(hub.y - hr))),
        min(shape[1], int(math.ceil(hub.x + hr))),
        min(shape[0], int(math.ceil(hub.y + hr))),
    )
    return union(box_of(ys, xs), hub_box), blades


def _tower_box(t: Tower, ti: int, hubs: list[Hub]) -> Box:
    """The tower's box; a hub of this tower on its top rows (front view) hides the tower above
    the hub's bottom."""
    box = t.box
    for hub in hubs:
        if hub.tower == ti and box[1] < hub.y < box[3] and abs(hub.x - t.top[0]) <= max(t.top_width, 2.0):
            box = (box[0], min(max(box[1], int(hub.y + hub.radius)), box[3] - 1), box[2], box[3])
    return box
