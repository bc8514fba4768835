"""Scoring a reported leading-edge line against the simulator's truth of its frame (:mod:`wtkit.rl.edge_truth`).

- :func:`score_edge` measures one reported line: its distance to the nearest visible true
  leading edge, the share of it that lies on that edge, the angle to the edge's local
  direction, the blade it matched, and what it lies on (:data:`KINDS`).
- :func:`summarise_scores` aggregates many frames (:class:`EdgeSummary`).

Coordinates are those of :class:`~wtkit.rl.edge_truth.EdgeTruth` (continuous pixels, pixel centres
at +0.5); a reported line is in pixel-index coordinates, to which :func:`score_edge` adds
``pixel_offset`` (0.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from wtkit.rl.edge_truth import EdgeTruth

Line = tuple[float, float, float, float]

#: What a reported line lies on, in the order they are tested.
KINDS = ("leading_edge", "tower", "trailing_edge", "blade", "other")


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
    "KINDS",
    "SAMPLE_STEP_PX",
    "EdgeScore",
    "EdgeSummary",
    "score_edge",
    "summarise_scores",
]
