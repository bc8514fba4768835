"""What the simulator renders: a labelled frame, its objects and its deferred depth image."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from wtkit.sim.background import ground_depth
from wtkit.sim.camera import CameraParams

CLASS_NAMES = ("rotor", "blade", "tower")


@dataclass(frozen=True)
class SceneObject:
    """One labelled object of a frame.

    Attributes:
        category: ``"rotor"``, ``"blade"`` or ``"tower"`` (class id = index in ``CLASS_NAMES``).
        turbine: turbine index (0 = main).
        blade: blade index 0-2 for blades, else None.
        part_ids: ``Frame.seg`` values belonging to the object (rotor = hub + 3 blades; tower
            includes the offshore transition piece).
        amodal_box: (x1, y1, x2, y2) float pixels of the full silhouette (may extend outside).
        amodal_px: silhouette pixels including those outside the frame.
        amodal_px_in_frame: silhouette pixels inside the frame (occlusion ignored).
    """

    category: str
    turbine: int
    blade: int | None
    part_ids: tuple[int, ...]
    amodal_box: tuple[float, float, float, float]
    amodal_px: int
    amodal_px_in_frame: int

    @property
    def class_id(self) -> int:
        return CLASS_NAMES.index(self.category)


@dataclass
class Frame:
    """A rendered, labelled image.

    Attributes:
        rgb: (H, W, 3) uint8 RGB.
        depth: (H, W) float32 planar z-depth (m); ground/sea included, ``inf`` where sky. Computed
            on first access (labels and images do not need it).
        seg: (H, W) int32 part id, -1 = sky/ground/sea/unlabelled.
        objects: labelled objects (those with at least one silhouette pixel in the frame).
        camera: the camera used.
        timings: seconds per stage (``build``, ``render``, ``post``, ``labels``, ``effects``, ``total``).
    """

    rgb: np.ndarray
    _depth: np.ndarray | Callable[[], np.ndarray] = dataclasses.field(repr=False)
    seg: np.ndarray
    objects: list[SceneObject]
    camera: CameraParams
    timings: dict[str, float]

    @property
    def depth(self) -> np.ndarray:
        if callable(self._depth):
            self._depth = self._depth()
        return self._depth


@dataclass(frozen=True)
class DepthImage:
    """Deferred full-resolution depth: the ground plane's depth with the bodies' depth inserted."""

    camera: CameraParams
    body_idx: np.ndarray
    body_depth: np.ndarray

    def __call__(self) -> np.ndarray:
        depth = ground_depth(self.camera)
        depth.reshape(-1)[self.body_idx] = self.body_depth
        return depth

