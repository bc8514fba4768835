"""Ground truth of the leading edge for the inspection env: where the blades' edges really are.

The perception (:mod:`wtkit.rl.perception`) reports one line, ``Percept.edge`` /
``info["edge"]``, that should lie on a blade's leading edge. This module gives, for the env's
current frame, what the simulator knows; :mod:`wtkit.rl.edge_score` scores a reported line
against it:

- :func:`frame_truth` projects the main turbine's three leading edges (and trailing edges) into
  the RGB image and keeps their visible parts: in front of the camera, inside the image and not
  hidden behind another body (compared with the rendered depth). It also keeps the rendered
  segmentation (pybullet body ids) to tell what lies either side of a reported line.
- :func:`env_truth` does so for a ``wtkit/TurbineInspection-v0`` env's current frame.

Conventions are those of :mod:`wtkit.sim.camera`: continuous pixel coordinates, x right, y down,
origin at the top-left corner of the top-left pixel (pixel centres at +0.5); depths are planar
metres. A line reported by the perception is in pixel-index coordinates (a Hough line through
pixel (row r, column c) reads (c, r)), so :func:`wtkit.rl.edge_score.score_edge` adds
``pixel_offset`` (0.5) to it.

The true edges of a blade are polylines of its mesh: the leading edge is
``BladeInfo.leading_edge`` (the chord's front point of every section, ``xc = 0`` in
:func:`wtkit.sim.turbine.blade_mesh`) and the trailing edge the ring vertices at ``xc = 1``
(:func:`wtkit.sim.sensors.trailing_edges`). Near the root the sections are circles, where neither
is a silhouette edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wtkit.sim.camera import CameraParams
from wtkit.sim.sensors import trailing_edges
from wtkit.sim.simulator import Simulator

#: Part names whose pixels count as tower (of any turbine: the main one and the distractors).
TOWER_PARTS = ("tower", "tp", "nacelle")
BLADE_PARTS = ("blade0", "blade1", "blade2")


@dataclass(frozen=True)
class EdgeTruth:
    """The simulator's truth for one camera frame (RGB resolution).

    Attributes:
        camera: the camera the truth was projected with.
        leading_edges: per blade of the main turbine (index = blade k), the visible pieces of its
            leading edge: a tuple of (n, 2) float arrays of pixel coordinates, root to tip, n >= 2.
        trailing_edges: the same for the trailing edges.
        seg: (H, W) int32 pybullet body id per pixel (-1: no body, i.e. sky or ground).
        depth: (H, W) float32 planar depth of the bodies (m), inf where there is none (the ground
            is painted, not a body; it never hides a blade from a camera above it).
        rgb: (H, W, 3) uint8 bare pybullet render (no sky, haze or sensor effects), for pictures.
        tower_ids: body ids of the towers, transition pieces and nacelles of every turbine.
        blade_ids: body ids of the main turbine's blades (blade k at index k).
        hub_id: body id of the main turbine's hub.
        pitch_deg: the main turbine's blade pitch (80-90 for a parked, feathered rotor: its
            leading edges then face the camera and run along the middle of the blades' images).
    """

    camera: CameraParams
    leading_edges: tuple[tuple[np.ndarray, ...], ...]
    trailing_edges: tuple[tuple[np.ndarray, ...], ...]
    seg: np.ndarray
    depth: np.ndarray
    rgb: np.ndarray
    tower_ids: frozenset[int]
    blade_ids: tuple[int, ...]
    hub_id: int
    pitch_deg: float = 0.0

    @property
    def width(self) -> int:
        return int(self.camera.width)

    @property
    def height(self) -> int:
        return int(self.camera.height)

    def visible_blades(self) -> list[int]:
        """Indices of the blades whose leading edge is visible somewhere in the image."""
        return [k for k, pieces in enumerate(self.leading_edges) if pieces]

    def visible_length_px(self, k: int) -> float:
        """Length in pixels of blade ``k``'s visible leading edge."""
        return float(sum(np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in self.leading_edges[k]))


def _densify(camera: CameraParams, poly: np.ndarray, step_px: float = 1.0, max_per_segment: int = 400) -> np.ndarray:
    """World polyline resampled so that consecutive points are about ``step_px`` apart in the image."""
    poly = np.asarray(poly, dtype=np.float64)
    uv, depth = camera.project(poly)
    out = [poly[:1]]
    for a in range(len(poly) - 1):
        if depth[a] > camera.near and depth[a + 1] > camera.near:
            n = int(np.clip(math.ceil(float(np.linalg.norm(uv[a + 1] - uv[a])) / step_px), 1, max_per_segment))
        else:
            n = 100
        t = np.arange(1, n + 1, dtype=np.float64)[:, None] / n
        out.append(poly[a] + t * (poly[a + 1] - poly[a]))
    return np.concatenate(out)


def _visible_pieces(
    camera: CameraParams,
    poly: np.ndarray,
    seg: np.ndarray,
    depth: np.ndarray,
    own_id: int,
    depth_tol_m: float,
    depth_tol_frac: float,
) -> tuple[np.ndarray, ...]:
    """Runs of visible points of a world polyline, as (n, 2) pixel arrays (n >= 2).

    A point is visible when it is in front of the camera, inside the image and, in the 3 x 3
    pixels around it, some pixel shows its own body or a depth no closer than its own depth minus
    ``max(depth_tol_m, depth_tol_frac * depth)`` (an edge lies on a silhouette: one of the pixels
    around it shows what is behind it unless something in front covers them all).
    """
    pts = _densify(camera, poly)
    uv, d = camera.project(pts)
    h, w = seg.shape
    ok = (d > camera.near) & np.isfinite(uv).all(axis=1)
    ok &= (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
    vis = np.zeros(len(pts), dtype=bool)
    idx = np.flatnonzero(ok)
    if idx.size:
        c = np.floor(uv[idx, 0]).astype(np.int64)
        r = np.floor(uv[idx, 1]).astype(np.int64)
        tol = np.maximum(depth_tol_m, depth_tol_frac * d[idx])
        seen = np.zeros(idx.size, dtype=bool)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = np.clip(r + dr, 0, h - 1), np.clip(c + dc, 0, w - 1)
                seen |= (seg[rr, cc] == own_id) | (depth[rr, cc] >= d[idx] - tol)
        vis[idx] = seen
    pieces = []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], vis.astype(np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        if b - a >= 2:
            pieces.append(uv[a:b].copy())
    return tuple(pieces)


def frame_truth(
    sim: Simulator,
    camera: CameraParams,
    turbine: int = 0,
    depth_tol_m: float = 0.5,
    depth_tol_frac: float = 0.02,
) -> EdgeTruth:
    """Render ``camera`` (bare pybullet image, no shadows) and project the true blade edges into it.

    Args:
        sim: a :class:`wtkit.sim.Simulator` with a built world.
        camera: the camera of the frame (its width/height are the RGB image's).
        turbine: index of the inspected turbine in ``sim.turbines`` (0: the main one, always built
            at full detail, the mesh the trailing edges are read from).
        depth_tol_m, depth_tol_frac: occlusion tolerance, ``max(depth_tol_m, depth_tol_frac * depth)``.
    """
    image = sim.body_image(camera, rgb=True)
    seg, depth = image.seg, image.depth
    info = sim.turbines[turbine]
    blade_ids = tuple(int(info.body_ids[name]) for name in BLADE_PARTS)
    tower_ids = frozenset(int(t.body_ids[p]) for t in sim.turbines for p in TOWER_PARTS if p in t.body_ids)
    les, tes = [], []
    for k, (blade, te) in enumerate(zip(info.blades, trailing_edges(info), strict=True)):
        les.append(_visible_pieces(camera, blade.leading_edge, seg, depth, blade_ids[k], depth_tol_m, depth_tol_frac))
        tes.append(_visible_pieces(camera, te, seg, depth, blade_ids[k], depth_tol_m, depth_tol_frac))
    return EdgeTruth(
        camera=camera,
        leading_edges=tuple(les),
        trailing_edges=tuple(tes),
        seg=seg,
        depth=depth,
        rgb=image.rgb,
        tower_ids=tower_ids,
        blade_ids=blade_ids,
        hub_id=int(info.body_ids["hub"]),
        pitch_deg=float(info.params.pitch_deg),
    )


def env_truth(env: Any, **kwargs: Any) -> EdgeTruth:
    """:func:`frame_truth` of a ``wtkit/TurbineInspection-v0`` env's current frame (after reset/step).

    Reads the env's simulator and camera (``env.unwrapped.simulator``, ``env.unwrapped.camera()``);
    the frame is the RGB camera's (``cfg.width`` x ``cfg.height``), the image ``info["edge"]`` is in.
    """
    base = env.unwrapped
    return frame_truth(base.simulator, base.camera(base.cfg.width, base.cfg.height), **kwargs)


__all__ = ["BLADE_PARTS", "TOWER_PARTS", "EdgeTruth", "env_truth", "frame_truth"]
