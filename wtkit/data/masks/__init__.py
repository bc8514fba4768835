"""Turbine instances (rotor, blade, tower boxes) from a semantic mask of real photographs.

A semantic mask says *what* a pixel is (background, blade, or tower with the nacelle and hub
painted as tower, as in the WTA dataset), not *which* turbine it belongs to. This package
separates instances as well as the mask allows, by the geometry of a turbine, in the order of
:func:`separate_instances` (:mod:`~wtkit.data.masks.instances`):

1. **Towers** (:mod:`~wtkit.data.masks.towers`) are tall, thin, roughly vertical runs of tower
   pixels. Each connected tower-class component is run-length encoded row by row and tracked
   from the bottom up; a track continues while the row's run stays narrower than ``head_ratio``
   times the track's running width and ends where the run widens (the nacelle) or vanishes. A
   track at least ``tower_aspect`` times taller than wide (``tower_aspect_cut`` when it leaves
   the image at the bottom) is a tower. Pieces of one tower cut by a blade in front of it are
   joined when they line up and the gap between them is blade or tower.
2. **Heads** (nacelle + hub) are the tower-class pixels left over. A head touching a tower's top,
   or above it with a blade in between, belongs to that tower (one head per tower); leftovers
   inside a tower's outline or under a tower's bottom are pieces of the tower.
3. **Hubs** (:mod:`~wtkit.data.masks.hubs`): the point of the head (and of its tower's top rows:
   in front views the hub is no wider than the tower and the track runs through it) from which
   rays inside the mask (:mod:`~wtkit.data.masks.rays`) reach the most of every blade. A tower
   whose top ends inside the image with a blade there but no head also gets a hub at its top.
   The hub's radius is how far the mask extends around it.
4. **Blades to hubs** (:mod:`~wtkit.data.masks.blades`): a hub claims a blade pixel when the
   straight ray from the hub to it stays inside the blade-or-tower mask (seams of up to
   ``ray_gap`` px crossed), since blades radiate from their hub. Of several hubs, the one whose
   circle through the pixel has the shortest arc inside the blade wins (a blade's own hub sees
   it square to its length); a hub never claims a long straight blade it sits beside the middle
   of (:class:`~wtkit.data.masks.axes.BladeAxes`); tower-top hubs only take what no head claims;
   a hub that wins less than its own area is dropped. Pixels of a component mostly claimed take
   the hub of the nearest claimed pixel.
5. **Blades of one rotor** (:mod:`~wtkit.data.masks.arms`) are split by their angle around the
   hub: the angular histogram of the rotor's pixels (those beyond twice the hub radius) breaks
   into arms at empty sectors of at least ``arm_gap_deg``; slivers next to the hub join the
   nearest arm.
6. **Orphans** (:mod:`~wtkit.data.masks.orphans`): blade components that no hub claims (the hub
   is out of the frame, hidden, or not painted) are one blade and one rotor each; collinear
   pieces of one blade cut by a tower are joined.

Boxes follow the synthetic labels (docs/dataset.md): ``rotor`` = hub + its blades (no nacelle),
``blade`` = one blade, ``tower`` = the tower without the nacelle. Boxes are half-open integer
pixel boxes ``(x1, y1, x2, y2)`` as in :mod:`wtkit.data.labels`. The thresholds are in pixels of
1920x1080 photographs (:class:`SeparationConfig`). What the masks cannot tell is listed in
docs/real-photos.md.

Everything here is pure (numpy/OpenCV in, dataclasses out).
"""

from wtkit.data.masks.config import SeparationConfig
from wtkit.data.masks.hubs import Hub
from wtkit.data.masks.instances import BLADE, CLASS_NAMES, ROTOR, TOWER, Instance, MaskInstances, separate_instances

__all__ = [
    "BLADE",
    "CLASS_NAMES",
    "ROTOR",
    "TOWER",
    "Hub",
    "Instance",
    "MaskInstances",
    "SeparationConfig",
    "separate_instances",
]
