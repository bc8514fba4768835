"""The inspection drone's sensors: its camera, and what the oracle's masks or the detector's boxes make of a frame.

The environment (:mod:`wtkit.rl.env`) reads the world only through the simulator's public sensor API
(:meth:`wtkit.sim.Simulator.body_image`, :attr:`~wtkit.sim.Simulator.main_turbine`,
:meth:`~wtkit.sim.Simulator.render_view`); this module turns what it reads into the inputs of
:func:`wtkit.rl.perception.perceive` (steps 3-5 of :mod:`wtkit.rl.perception`):

- ``perception="oracle"``: the rotor box from the main rotor's visible pixels in the depth camera's
  segmentation (:func:`oracle_view`, :func:`oracle_percept`);
- ``perception="yolo"``: the target's box from the detector's output, the blade boxes inside it and
  the hub where they meet (:func:`detection_percept`; the target box itself comes from
  :mod:`wtkit.rl.tracker`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from wtkit.errors import ConfigError
from wtkit.rl.config import EnvConfig
from wtkit.rl.leading_edge import blade_regions_from_boxes, blade_regions_from_mask
from wtkit.rl.perception import Percept, downsample_depth, mask_box, perceive
from wtkit.rl.tracker import Box, hub_from_blade_boxes, rotor_blades
from wtkit.sim.background import ground_depth
from wtkit.sim.camera import CameraParams
from wtkit.sim.drone import Kinematics
from wtkit.sim.simulator import Simulator

#: ``(depth, rotor, blades, hub)`` of the depth camera: planar metres (ground included, inf = sky),
#: the main rotor's visible pixels (hub and blades), the blade index of each pixel (-1: none) and the hub's.
OracleView = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def make_detector(weights: str | Path, cfg: EnvConfig) -> Any:
    """The :class:`~wtkit.detect.Detector` of yolo perception with ``cfg``'s input size, confidence
    (the tracker's lower one when ``track_target``), device and compile setting."""
    return cfg.detector_settings(weights).build()


def detector_classes(detector: Any) -> dict[str, int]:
    """Class indices of ``rotor``, ``blade`` (and ``tower`` when present) in the detector's output.

    Raises:
        ConfigError: the detector has no ``rotor`` or no ``blade`` class.
    """
    names = [str(n) for n in (getattr(detector, "names", None) or ("rotor", "blade", "tower"))]
    missing = [n for n in ("rotor", "blade") if n not in names]
    if missing:
        raise ConfigError(
            f"weights: the detector's classes {names} lack {' and '.join(missing)!s} "
            "(yolo perception needs a rotor and a blade class)"
        )
    return {n: names.index(n) for n in ("rotor", "blade", "tower") if n in names}


def drone_camera(kin: Kinematics, cfg: EnvConfig, width: int, height: int) -> CameraParams:
    """The drone's forward camera of ``width`` x ``height`` pixels: at its position, looking along its
    heading on a levelled gimbal, with ``cfg``'s field of view and clip planes."""
    yaw = kin.rpy[2]
    pos = kin.position
    fwd = (math.cos(yaw), math.sin(yaw), 0.0)
    target = (pos[0] + fwd[0], pos[1] + fwd[1], pos[2])
    return CameraParams(
        position=tuple(pos),
        target=target,
        up=(0.0, 0.0, 1.0),
        fov_deg=cfg.fov_deg,
        width=width,
        height=height,
        near=cfg.near_m,
        far=cfg.far_m,
    )


def oracle_view(sim: Simulator, camera: CameraParams) -> OracleView:
    """Depth and the main rotor's visible masks from ``camera`` (see :data:`OracleView`).

    Only the bare render is needed (:meth:`~wtkit.sim.Simulator.body_image`: no sky, haze, effects
    or amodal labels); the ground's depth fills the pixels without a body.
    """
    rotor = sim.main_turbine.rotor_body_ids
    image = sim.body_image(camera)
    seg = image.seg
    depth = ground_depth(camera)
    np.copyto(depth, image.depth, where=seg >= 0)
    blade_ids = np.full((camera.height, camera.width), -1, dtype=np.int8)
    for k, body in enumerate(rotor[1:]):
        blade_ids[seg == body] = k
    hub = seg == rotor[0]
    return depth, (blade_ids >= 0) | hub, blade_ids, hub


def oracle_percept(view: OracleView, cfg: EnvConfig, feathered_rotor: bool) -> Percept:
    """The percept of an :data:`OracleView`: the rotor's mask box (confidence 1), the blades' pixels and
    the hub's box centre; ``feathered_rotor``: the blades are pitched beyond ``edge.feathered_pitch_deg``."""
    depth, mask, blades, hub = view
    sx, sy = cfg.width / cfg.depth_width, cfg.height / cfg.depth_height
    box = mask_box(mask, sx, sy)
    conf = 1.0 if box is not None else 0.0
    regions, hub_xy = None, None
    if cfg.edge.blade_only:
        regions = blade_regions_from_mask(blades, cfg.width, cfg.height, cfg.edge.region_pad_px)
    if box is not None:
        hub_box = mask_box(hub, sx, sy)
        hub_box = hub_box if hub_box is not None else box
        hub_xy = (0.5 * (hub_box[0] + hub_box[2]), 0.5 * (hub_box[1] + hub_box[3]))
    feathered = regions is not None and feathered_rotor
    return perceive(box, conf, depth, cfg.width, cfg.height, cfg.edge, cfg.far_m, regions, hub_xy, feathered)


def detection_percept(
    xyxy: np.ndarray,
    scores: np.ndarray,
    cls: np.ndarray,
    target: tuple[Box, float] | None,
    depth: np.ndarray,
    cfg: EnvConfig,
    classes: dict[str, int],
    feathered_rotor: bool,
) -> Percept:
    """The percept of one frame's detections (``xyxy``, ``scores``, ``cls``) given the target rotor's
    ``(box, confidence)`` (None: not detected) and the frame's full-resolution ``depth``.

    The blade boxes inside the target's box (minus the tower boxes) are the blades' pixels and the
    hub is where they meet; the depth is area-averaged to the depth camera's resolution first.
    ``classes``: :func:`detector_classes`; ``feathered_rotor`` as for :func:`oracle_percept`.
    """
    box, conf = target if target is not None else (None, 0.0)
    regions, hub_xy = None, None
    if box is not None:
        e = cfg.edge
        mine = rotor_blades(box, xyxy, scores, cls, classes["blade"], e.blade_conf, e.blade_overlap)
        hub_xy = hub_from_blade_boxes(xyxy[mine], box)
        if e.blade_only:
            tower = classes.get("tower")
            towers = (
                xyxy[(cls.astype(int) == tower) & (scores >= e.blade_conf)]
                if tower is not None and e.exclude_towers
                else []
            )
            regions = blade_regions_from_boxes(xyxy[mine], np.asarray(towers), cfg.width, cfg.height, e.region_pad_px)
    low = downsample_depth(depth, cfg.depth_width, cfg.depth_height, cfg.far_m)
    feathered = regions is not None and feathered_rotor
    return perceive(box, conf, low, cfg.width, cfg.height, cfg.edge, cfg.far_m, regions, hub_xy, feathered)
