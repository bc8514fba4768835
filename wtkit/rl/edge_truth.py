"""Ground truth of the leading edge for the inspection env: where the blades' edges really are.

The perception (:mod:`wtkit.rl.perception`) reports one line, ``Percept.edge`` /
``info["edge"]``, that should lie on a blade's leading edge. This module gives, for the env's
current frame, what the simulator knows, and scores a reported line against it:

- :func:`frame_truth` projects the main turbine's three leading edges (and trailing edges) into
  the RGB image and keeps their visible parts: in front of the camera, inside the image and not
  hidden behind another body (compared with the rendered depth). It also keeps the rendered
  segmentation (pybullet body ids) to tell what lies either side of a reported line.
- :func:`score_edge` measures one reported line: its distance to the nearest visible true
  leading edge, the share of it that lies on that edge, the angle to the edge's local
  direction, the blade it matched, and what it lies on (:data:`KINDS`).
- :func:`summarise_scores` aggregates many frames (:class:`EdgeSummary`).

Conventions are those of :mod:`wtkit.sim.camera`: continuous pixel coordinates, x right, y down,
origin at the top-left corner of the top-left pixel (pixel centres at +0.5); depths are planar
metres. A line reported by the perception is in pixel-index coordinates (a Hough line through
pixel (row r, column c) reads (c, r)), so :func:`score_edge` adds ``pixel_offset`` (0.5) to it.

The true edges of a blade are polylines of its mesh: the leading edge is
``BladeInfo.leading_edge`` (the chord's front point of every section, ``xc = 0`` in
:func:`wtkit.sim.turbine.blade_mesh`) and the trailing edge the ring vertices at ``xc = 1``.
Near the root the sections are circles, where neither is a silhouette edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from wtkit.sim.camera import CameraParams, linear_depth

Line = tuple[float, float, float, float]

#: What a reported line lies on, in the order they are tested.
KINDS = ("leading_edge", "tower", "trailing_edge", "blade", "other")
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


@dataclass(frozen=True)
class EdgeScore:
    """One reported line against the truth of its frame.

    The line is sampled every :data:`SAMPLE_STEP_PX` (at least 9 samples, end points included);
    each sample's distance to a blade's visible leading edge is its distance to the nearest
    point of any visible piece of that polyline.

    Attributes:
        kind: what the line lies on, the first of :data:`KINDS` that applies:
            ``leading_edge``: at least ``min_coverage`` of its samples lie within ``tol_px`` of one
            blade's visible leading edge and the angle to it is <= ``tol_deg``; ``tower``: more
            than half of its samples have a tower, transition-piece or nacelle pixel (of any
            turbine) within ``probe_px`` across the line (either side, along its normal) and no
            blade pixel of the main turbine there; ``trailing_edge``: as ``leading_edge``, against
            the trailing edges; ``blade``: more than half of its samples have a main-turbine blade
            pixel within ``probe_px``; ``other``: the rest (the hub, background turbines, nothing).
        blade: the blade whose leading edge is nearest (smallest median sample distance; None
            when no leading edge is visible).
        distance_px: median distance of the samples to that leading edge (inf without one).
        max_distance_px: largest sample distance (e.g. the end of a line that runs on over the hub).
        coverage: fraction of the samples within ``tol_px`` of it.
        angle_deg: median over the samples of the angle between the line and the direction of
            the leading edge at the sample's nearest point, in [0, 90] (nan without one).
        te_blade, te_distance_px, te_max_distance_px, te_coverage, te_angle_deg: the same
            against the nearest visible trailing edge.
        tower_share: fraction of the samples that count as tower (see ``kind``).
        blade_share: fraction of the samples with a main-turbine blade pixel within ``probe_px``.
        length_px: length of the line.
        tol_px, tol_deg, min_coverage: what ``kind`` was decided with (:meth:`classify` for others).
        sample_distances_px, te_sample_distances_px: the per-sample distances (for :meth:`classify`).
    """

    kind: str
    blade: int | None
    distance_px: float
    max_distance_px: float
    coverage: float
    angle_deg: float
    te_blade: int | None
    te_distance_px: float
    te_max_distance_px: float
    te_coverage: float
    te_angle_deg: float
    tower_share: float
    blade_share: float
    length_px: float
    tol_px: float
    tol_deg: float
    min_coverage: float
    sample_distances_px: tuple[float, ...] = ()
    te_sample_distances_px: tuple[float, ...] = ()

    def classify(self, tol_px: float, tol_deg: float, min_coverage: float | None = None) -> str:
        """The ``kind`` this line has with the given tolerances (``min_coverage`` None: the score's own)."""
        need = self.min_coverage if min_coverage is None else min_coverage
        if _covered(self.sample_distances_px, tol_px) >= need and self.angle_deg <= tol_deg:
            return "leading_edge"
        if self.tower_share > 0.5:
            return "tower"
        if _covered(self.te_sample_distances_px, tol_px) >= need and self.te_angle_deg <= tol_deg:
            return "trailing_edge"
        if self.blade_share > 0.5:
            return "blade"
        return "other"

    @property
    def within_tolerance(self) -> bool:
        """The line lies on a true leading edge."""
        return self.kind == "leading_edge"

    @property
    def on_tower(self) -> bool:
        return self.kind == "tower"


def _covered(distances: tuple[float, ...], tol_px: float) -> float:
    if not distances:
        return 0.0
    return float(np.mean(np.asarray(distances) <= tol_px))


@dataclass(frozen=True)
class EdgeSummary:
    """Aggregate of many frames' scores.

    Attributes:
        frames: scored frames (each with a reported line).
        missing: frames of the same selection where no line was reported (not in the shares).
        share: fraction of the scored frames per kind (:data:`KINDS`).
        share_within_tolerance: ``share["leading_edge"]``.
        share_on_tower: ``share["tower"]``.
        median_distance_px, median_angle_deg: medians over the scored frames (of each line's
            median distance and angle to its nearest visible leading edge).
        tol_px, tol_deg, min_coverage: what the kinds were decided with.
        distance_quantiles_px, angle_quantiles_deg, coverage_quantiles: quantiles (p10..p90) of
            the lines' distance, angle and coverage.
    """

    frames: int
    missing: int
    share: dict[str, float]
    share_within_tolerance: float
    share_on_tower: float
    median_distance_px: float
    median_angle_deg: float
    tol_px: float
    tol_deg: float
    min_coverage: float
    distance_quantiles_px: dict[str, float] = field(default_factory=dict)
    angle_quantiles_deg: dict[str, float] = field(default_factory=dict)
    coverage_quantiles: dict[str, float] = field(default_factory=dict)


# -- truth ------------------------------------------------------------------------------------


def _trailing_edge(turbine: Any) -> list[np.ndarray]:
    """World trailing-edge polylines (K, 3), root to tip, of a built turbine's blades."""
    from wtkit.sim.world import turbine_parts

    out = []
    for part in turbine_parts(turbine.params, lod=0):  # the main turbine is always built at lod 0
        if not part.name.startswith("blade"):
            continue
        mesh = part.shape.mesh
        te_local = mesh.vertices[: mesh.n_rings * mesh.ring_size : mesh.ring_size]  # xc = 1: ring vertex 0
        out.append((te_local * part.scale) @ part.rotation.T + part.translation)
    return out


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
    sim: Any,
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
    _, _, rgba, zbuf, seg_raw = sim.camera_image(camera, shadow=False)
    h, w = camera.height, camera.width
    seg = np.asarray(seg_raw, dtype=np.int32).reshape(h, w)
    zbuf = np.asarray(zbuf, dtype=np.float32).reshape(h, w)
    depth = np.where(seg >= 0, linear_depth(zbuf, camera.near, camera.far), np.inf).astype(np.float32)
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3].copy()
    info = sim.turbines[turbine]
    blade_ids = tuple(int(info.body_ids[name]) for name in BLADE_PARTS)
    tower_ids = frozenset(int(t.body_ids[p]) for t in sim.turbines for p in TOWER_PARTS if p in t.body_ids)
    les, tes = [], []
    for k, (blade, te) in enumerate(zip(info.blades, _trailing_edge(info), strict=True)):
        les.append(_visible_pieces(camera, blade.leading_edge, seg, depth, blade_ids[k], depth_tol_m, depth_tol_frac))
        tes.append(_visible_pieces(camera, te, seg, depth, blade_ids[k], depth_tol_m, depth_tol_frac))
    return EdgeTruth(
        camera=camera,
        leading_edges=tuple(les),
        trailing_edges=tuple(tes),
        seg=seg,
        depth=depth,
        rgb=rgb,
        tower_ids=tower_ids,
        blade_ids=blade_ids,
        hub_id=int(info.body_ids["hub"]),
        pitch_deg=float(info.params.pitch_deg),
    )


def env_truth(env: Any, **kwargs: Any) -> EdgeTruth:
    """:func:`frame_truth` of a ``wtkit/TurbineInspection-v0`` env's current frame (after reset/step).

    Reads the env's simulator and camera (``env.unwrapped._sim``, ``env.unwrapped._camera``);
    the frame is the RGB camera's (``cfg.width`` x ``cfg.height``), the image ``info["edge"]`` is in.
    """
    base = env.unwrapped
    return frame_truth(base._sim, base._camera(base.cfg.width, base.cfg.height), **kwargs)


# -- scoring ----------------------------------------------------------------------------------


def _nearest_on_polyline(points: np.ndarray, poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance of each point to a polyline and the direction (vector) of the polyline's segment nearest to it."""
    a, b = poly[:-1], poly[1:]
    ab = b - a
    l2 = np.maximum((ab**2).sum(-1), 1e-12)
    t = np.clip(((points[:, None, :] - a[None]) * ab[None]).sum(-1) / l2[None], 0.0, 1.0)
    near = a[None] + t[..., None] * ab[None]
    dist = np.linalg.norm(points[:, None, :] - near, axis=-1)
    j = np.argmin(dist, axis=1)
    return dist[np.arange(len(points)), j], ab[j]


def _angles_deg(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Angles between the undirected direction ``u`` (2,) and each row of ``v`` (n, 2), in [0, 90] degrees."""
    nu = float(np.linalg.norm(u))
    nv = np.linalg.norm(v, axis=1)
    c = np.abs(v @ u) / np.maximum(nu * nv, 1e-12)
    return np.degrees(np.arccos(np.clip(c, 0.0, 1.0)))


def _match(
    pts: np.ndarray, direction: np.ndarray, edges: tuple[tuple[np.ndarray, ...], ...]
) -> tuple[int | None, np.ndarray, float]:
    """(blade, per-sample distances, median angle) of the line's samples against the nearest visible polyline."""
    best: tuple[int | None, np.ndarray, float] = (None, np.full(len(pts), np.inf), math.nan)
    best_median = math.inf
    for k, pieces in enumerate(edges):
        if not pieces:
            continue
        dist = np.full(len(pts), np.inf)
        tangent = np.zeros((len(pts), 2))
        for poly in pieces:
            d, t = _nearest_on_polyline(pts, poly)
            closer = d < dist
            dist[closer], tangent[closer] = d[closer], t[closer]
        median = float(np.median(dist))
        if median < best_median:
            best_median = median
            best = (k, dist, float(np.median(_angles_deg(direction, tangent))))
    return best


#: Spacing of a reported line's samples (px).
SAMPLE_STEP_PX = 2.0


def _line_samples(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    n = max(9, int(math.ceil(float(np.linalg.norm(b - a)) / SAMPLE_STEP_PX)) + 1)
    return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)


def _side_shares(truth: EdgeTruth, pts: np.ndarray, direction: np.ndarray, probe_px: int) -> tuple[float, float]:
    """(tower share, blade share) of the line's samples (see :class:`EdgeScore`)."""
    normal = np.array([-direction[1], direction[0]]) / max(float(np.linalg.norm(direction)), 1e-9)
    offsets = np.arange(-probe_px, probe_px + 1, dtype=np.float64)
    probes = pts[:, None, :] + offsets[None, :, None] * normal[None, None, :]  # (n, 2 probe_px + 1, 2)
    h, w = truth.seg.shape
    c = np.floor(probes[..., 0]).astype(np.int64)
    r = np.floor(probes[..., 1]).astype(np.int64)
    inside = (c >= 0) & (c < w) & (r >= 0) & (r < h)
    ids = np.where(inside, truth.seg[np.clip(r, 0, h - 1), np.clip(c, 0, w - 1)], -1)
    tower = np.isin(ids, list(truth.tower_ids)).any(axis=1)
    blade = np.isin(ids, list(truth.blade_ids)).any(axis=1)
    return float(np.mean(tower & ~blade)), float(np.mean(blade))


def _summary_of(dist: np.ndarray, tol_px: float) -> tuple[float, float, float]:
    """(median, max, coverage) of per-sample distances (inf, inf, 0 without a visible edge)."""
    if not np.isfinite(dist).any():
        return math.inf, math.inf, 0.0
    return float(np.median(dist)), float(dist.max()), float(np.mean(dist <= tol_px))


def score_edge(
    edge: Line,
    truth: EdgeTruth,
    tol_px: float = 6.0,
    tol_deg: float = 6.0,
    min_coverage: float = 0.8,
    probe_px: int = 3,
    pixel_offset: float = 0.5,
) -> EdgeScore:
    """Score one reported line against its frame's truth.

    Args:
        edge: (x1, y1, x2, y2) as the perception reports it (pixel-index coordinates).
        truth: the frame's :class:`EdgeTruth`.
        tol_px: largest distance (px) of a sample to a true edge that counts as on it.
        tol_deg: largest angle (degrees) to its direction that counts as on it.
        min_coverage: fraction of the samples that must be within ``tol_px`` (the rest may run on
            past the visible edge, e.g. over the hub).
        probe_px: how far across the line (px, along its normal, either side) the segmentation is read.
        pixel_offset: added to the reported coordinates to get the camera's continuous ones.
    """
    x1, y1, x2, y2 = (float(v) + pixel_offset for v in edge)
    a, b = np.array([x1, y1]), np.array([x2, y2])
    direction = b - a
    if float(np.linalg.norm(direction)) < 1e-9:
        direction = np.array([1.0, 0.0])
    pts = _line_samples(a, b)
    blade, dist, angle = _match(pts, direction, truth.leading_edges)
    te_blade, te_dist, te_angle = _match(pts, direction, truth.trailing_edges)
    tower_share, blade_share = _side_shares(truth, pts, direction, probe_px)
    med, mx, cov = _summary_of(dist, tol_px)
    te_med, te_mx, te_cov = _summary_of(te_dist, tol_px)
    score = EdgeScore(
        kind="",
        blade=blade,
        distance_px=med,
        max_distance_px=mx,
        coverage=cov,
        angle_deg=angle,
        te_blade=te_blade,
        te_distance_px=te_med,
        te_max_distance_px=te_mx,
        te_coverage=te_cov,
        te_angle_deg=te_angle,
        tower_share=tower_share,
        blade_share=blade_share,
        length_px=float(np.linalg.norm(b - a)),
        tol_px=float(tol_px),
        tol_deg=float(tol_deg),
        min_coverage=float(min_coverage),
        sample_distances_px=tuple(float(v) for v in dist),
        te_sample_distances_px=tuple(float(v) for v in te_dist),
    )
    return replace(score, kind=score.classify(tol_px, tol_deg))


QUANTILES = (0.1, 0.25, 0.5, 0.75, 0.9)


def _quantiles(values: list[float]) -> dict[str, float]:
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return {}
    return {f"p{round(100 * q)}": float(np.quantile(v, q)) for q in QUANTILES}


def summarise_scores(
    scores: list[EdgeScore],
    missing: int = 0,
    tol_px: float | None = None,
    tol_deg: float | None = None,
    min_coverage: float | None = None,
) -> EdgeSummary:
    """Aggregate frame scores; ``missing`` frames of the same selection had no line.

    ``tol_px``/``tol_deg``/``min_coverage`` re-decide the kinds (and coverage) with other values
    (default: the scores' own, which must then agree).
    """
    own = {(s.tol_px, s.tol_deg, s.min_coverage) for s in scores}
    if (tol_px is None or tol_deg is None or min_coverage is None) and len(own) > 1:
        raise ValueError(f"summarise_scores: scores decided with different tolerances {sorted(own)}")
    own_px, own_deg, own_cov = own.pop() if own else (6.0, 6.0, 0.8)
    tol_px = own_px if tol_px is None else float(tol_px)
    tol_deg = own_deg if tol_deg is None else float(tol_deg)
    min_coverage = own_cov if min_coverage is None else float(min_coverage)
    n = len(scores)
    kinds = [s.classify(tol_px, tol_deg, min_coverage) for s in scores]
    share = {k: (kinds.count(k) / n if n else 0.0) for k in KINDS}
    dq = _quantiles([s.distance_px for s in scores])
    aq = _quantiles([s.angle_deg for s in scores])
    return EdgeSummary(
        frames=n,
        missing=int(missing),
        share=share,
        share_within_tolerance=share["leading_edge"],
        share_on_tower=share["tower"],
        median_distance_px=dq.get("p50", math.nan),
        median_angle_deg=aq.get("p50", math.nan),
        tol_px=tol_px,
        tol_deg=tol_deg,
        min_coverage=min_coverage,
        distance_quantiles_px=dq,
        angle_quantiles_deg=aq,
        coverage_quantiles=_quantiles([_covered(s.sample_distances_px, tol_px) for s in scores]),
    )


__all__ = [
    "SAMPLE_STEP_PX",
    "KINDS",
    "EdgeScore",
    "EdgeSummary",
    "EdgeTruth",
    "env_truth",
    "frame_truth",
    "score_edge",
    "summarise_scores",
]
