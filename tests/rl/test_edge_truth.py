"""Ground truth of the leading edge (wtkit.rl.edge_truth) on real rendered frames: projection,
visibility, and the scoring of lines placed on a leading edge, a trailing edge and the tower."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest

import wtkit.rl  # noqa: F401  (registers the env)
from wtkit.rl import ENV_ID
from wtkit.rl.edge_score import EdgeScore, score_edge, summarise_scores
from wtkit.rl.edge_truth import env_truth, frame_truth
from wtkit.sim import CameraParams, Simulator, load_scene_config, sample_scene

W, H = 160, 120
SMALL = {"width": W, "height": H, "depth_width": 80, "depth_height": 60}
FOV = 73.74


def _front_camera(turbine, distance_m: float) -> CameraParams:
    """A camera upwind of the rotor, on its axis, looking at the hub (the inspection side)."""
    eye = np.asarray(turbine.hub_xyz) + distance_m * np.asarray(turbine.rotor_axis)
    return CameraParams(
        position=tuple(float(v) for v in eye),
        target=tuple(float(v) for v in turbine.hub_xyz),
        fov_deg=FOV,
        width=W,
        height=H,
        near=0.1,
        far=1000.0,
    )


@pytest.fixture(scope="module")
def scene():
    """An operating (not feathered) rotor seen from 25 m in front of its hub, its tower clear of blades."""
    cfg = load_scene_config(None)
    sim = Simulator(cfg, W, H)
    try:
        for seed in range(40):
            params = sample_scene(np.random.default_rng([seed, 0]), cfg, W, H)
            if params.turbines[0].pitch_deg > 45.0:
                continue
            sim.build(params)
            cam = _front_camera(sim.turbines[0], 25.0)
            truth = frame_truth(sim, cam)
            if _tower_boundary(truth) is not None and len(truth.visible_blades()) == 3:
                yield sim, cam, truth
                return
        pytest.fail("no scene with three visible blades and a clear tower in 40 seeds")
    finally:
        sim.close()


def _tower_boundary(truth, min_rows: int = 25):
    """Left boundary of the tower over rows with no blade pixel nearby: ((x_top, y_top), (x_bot, y_bot))."""
    tower = np.isin(truth.seg, list(truth.tower_ids))
    blade = np.isin(truth.seg, list(truth.blade_ids))
    rows = []
    for r in range(truth.height // 2, truth.height - 2):
        cols = np.flatnonzero(tower[r])
        if cols.size < 4:
            rows = []
            continue
        lo, hi = max(cols[0] - 8, 0), min(cols[-1] + 9, truth.width)
        if blade[r, lo:hi].any() or cols[0] < 8:
            rows = []
            continue
        rows.append((int(cols[0]), r))
    if len(rows) < min_rows:
        return None
    return rows[0], rows[-1]


def _straight_part(piece: np.ndarray, length_px: float, keep=lambda p: True):
    """End points (a, b) of a stretch of ``length_px`` of a polyline that is straight within 0.3 px."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(piece, axis=0), axis=1))])
    for i in range(len(piece)):
        j = int(np.searchsorted(arc, arc[i] + length_px))
        if j >= len(piece):
            break
        a, b = piece[i], piece[j]
        d = b - a
        off = np.abs((piece[i : j + 1] - a) @ np.array([-d[1], d[0]])) / np.linalg.norm(d)
        if off.max() < 0.3 and keep(piece[i : j + 1]):
            return a, b
    return None


def _as_reported(a, b, shift=(0.0, 0.0)):
    """A line (x1, y1, x2, y2) in the perception's pixel-index coordinates (continuous - 0.5)."""
    return (a[0] - 0.5 + shift[0], a[1] - 0.5 + shift[1], b[0] - 0.5 + shift[0], b[1] - 0.5 + shift[1])


def test_projected_leading_edges_lie_on_their_blades(scene):
    _, _, truth = scene
    assert truth.seg.shape == (H, W) and truth.rgb.shape == (H, W, 3)
    for k in range(3):
        pts = np.concatenate(truth.leading_edges[k])
        c = np.floor(pts[:, 0]).astype(int)
        r = np.floor(pts[:, 1]).astype(int)
        own = np.zeros(len(pts), dtype=bool)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                own |= truth.seg[np.clip(r + dr, 0, H - 1), np.clip(c + dc, 0, W - 1)] == truth.blade_ids[k]
        # an edge lies on the blade's silhouette: its own pixels within 1 px (a wrong pose lands on sky)
        assert own.mean() > 0.95, (k, own.mean())
        assert truth.visible_length_px(k) > 20


def test_leading_edge_is_on_the_leading_side_of_a_clockwise_rotor(scene):
    """Seen from upwind the rotor turns clockwise: each blade's leading edge is on the side it moves to."""
    sim, cam, truth = scene
    hub_px, _ = cam.project(np.asarray(sim.turbines[0].hub_xyz)[None])
    for k in range(3):
        le = np.concatenate(truth.leading_edges[k])
        te = np.concatenate(truth.trailing_edges[k])
        radial = le[len(le) // 2] - hub_px[0]
        motion = np.array([-radial[1], radial[0]])  # clockwise on screen (x right, y down)
        side_le = (le - hub_px[0]) @ motion
        side_te = (te - hub_px[0]) @ motion
        assert np.median(side_le) > np.median(side_te), k


def test_a_line_on_a_leading_edge_scores_within_tolerance(scene):
    _, _, truth = scene
    k = max(range(3), key=truth.visible_length_px)
    piece = max(truth.leading_edges[k], key=len)
    a, b = _straight_part(piece, 20.0)
    s = score_edge(_as_reported(a, b), truth)
    assert s.kind == "leading_edge" and s.within_tolerance
    assert s.blade == k
    assert s.distance_px < 0.5 and s.angle_deg < 3.0 and s.coverage == 1.0  # the edge bends a little
    # moved 12 px across itself it is no longer on the leading edge ...
    n = np.array([-(b - a)[1], (b - a)[0]]) / np.linalg.norm(b - a)
    moved = score_edge(_as_reported(a, b, 12 * n), truth)
    assert moved.kind != "leading_edge" and moved.distance_px > 10
    # ... nor turned by 15 degrees about its midpoint
    m, half = (a + b) / 2, (b - a) / 2
    c, sn = math.cos(math.radians(15)), math.sin(math.radians(15))
    turned = np.array([c * half[0] - sn * half[1], sn * half[0] + c * half[1]])
    t = score_edge(_as_reported(m - turned, m + turned), truth)
    assert t.kind != "leading_edge" and 12 < t.angle_deg < 18


def test_a_line_on_a_trailing_edge_scores_trailing_edge(scene):
    _, _, truth = scene
    les = [p for pieces in truth.leading_edges for p in pieces]

    def far_from_le(part):
        d = np.min([np.min(np.linalg.norm(part[:, None] - p[None], axis=-1), axis=1) for p in les], axis=0)
        return d.min() > 8.0

    found = None
    for k in range(3):
        for piece in truth.trailing_edges[k]:
            found = _straight_part(piece, 14.0, far_from_le)
            if found:
                break
        if found:
            break
    assert found is not None, "no straight trailing-edge stretch 8 px from every leading edge"
    s = score_edge(_as_reported(*found), truth, tol_px=4.0)
    assert s.kind == "trailing_edge", s
    assert s.te_distance_px < 0.5 and s.distance_px > 4.0


def test_a_line_on_the_tower_is_on_tower_and_one_beside_it_is_not(scene):
    _, _, truth = scene
    (x0, y0), (x1, y1) = _tower_boundary(truth)
    s = score_edge((x0, y0, x1, y1), truth)
    assert s.on_tower and s.kind == "tower", s
    assert s.tower_share > 0.9 and s.blade_share == 0.0
    # the same line 8 px to the left, in the sky beside the tower
    beside = score_edge((x0 - 8, y0, x1 - 8, y1), truth)
    assert beside.kind == "other" and beside.tower_share == 0.0


def test_occluded_parts_of_a_leading_edge_are_dropped(scene):
    """A box between the camera and the hub hides the blade roots: their leading edges are cut there."""
    import pybullet as p

    sim, cam, truth = scene
    eye, hub = np.asarray(cam.position), np.asarray(sim.turbines[0].hub_xyz)
    centre = eye + 0.4 * (hub - eye)  # 10 m in front of the camera
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[1.5, 1.5, 1.5], physicsClientId=sim.client)
    box = p.createMultiBody(baseVisualShapeIndex=vis, basePosition=centre.tolist(), physicsClientId=sim.client)
    try:
        hidden = frame_truth(sim, cam)
    finally:
        p.removeBody(box, physicsClientId=sim.client)
    covered = hidden.seg == box
    assert covered.sum() > 100
    # pixels whose whole 5 x 5 neighbourhood is the box
    inner = covered.copy()
    for dr in range(-2, 3):
        for dc in range(-2, 3):
            inner &= np.roll(np.roll(covered, dr, 0), dc, 1)
    total_before = sum(truth.visible_length_px(k) for k in range(3))
    total_after = sum(hidden.visible_length_px(k) for k in range(3))
    assert total_after < total_before - 20
    for pieces in hidden.leading_edges:
        for piece in pieces:
            c, r = np.floor(piece[:, 0]).astype(int), np.floor(piece[:, 1]).astype(int)
            assert not inner[r, c].any()


def test_env_truth_matches_the_env_frame():
    env = gymnasium.make(ENV_ID, perception="oracle", config=SMALL)
    try:
        _, info = env.reset(seed=3)
        truth = env_truth(env)
    finally:
        env.close()
    assert truth.seg.shape == (H, W) and (truth.width, truth.height) == (W, H)
    assert truth.visible_blades(), "the start pose shows the rotor"
    x0, y0, x1, y1 = info["box"]  # the oracle's rotor box (from the 80 x 60 depth camera's mask)
    pts = np.concatenate([p for pieces in truth.leading_edges for p in pieces])
    inside = (pts[:, 0] >= x0 - 3) & (pts[:, 0] <= x1 + 3) & (pts[:, 1] >= y0 - 3) & (pts[:, 1] <= y1 + 3)
    assert inside.all()


def _score(**kw):
    base = dict(
        kind="",
        blade=0,
        distance_px=1.0,
        max_distance_px=2.0,
        coverage=1.0,
        angle_deg=1.0,
        te_blade=0,
        te_distance_px=30.0,
        te_max_distance_px=40.0,
        te_coverage=0.0,
        te_angle_deg=1.0,
        tower_share=0.0,
        blade_share=1.0,
        length_px=40.0,
        tol_px=6.0,
        tol_deg=6.0,
        min_coverage=0.8,
        sample_distances_px=(1.0,) * 10,
        te_sample_distances_px=(30.0,) * 10,
    )
    base.update(kw)
    s = EdgeScore(**base)
    return EdgeScore(**{**base, "kind": s.classify(s.tol_px, s.tol_deg)})


def test_summary_shares_medians_and_other_tolerances():
    on = _score(distance_px=1.0, sample_distances_px=(1.0,) * 10)
    near = _score(distance_px=5.0, angle_deg=2.0, sample_distances_px=(5.0,) * 10)
    tower = _score(
        distance_px=40.0, angle_deg=3.0, tower_share=0.9, blade_share=0.0, sample_distances_px=(40.0,) * 10
    )
    half = _score(distance_px=8.0, sample_distances_px=(1.0,) * 6 + (20.0,) * 4)  # 60 % on the edge
    assert [s.kind for s in (on, near, tower, half)] == ["leading_edge", "leading_edge", "tower", "blade"]
    summary = summarise_scores([on, near, tower, half], missing=2)
    assert summary.frames == 4 and summary.missing == 2
    assert summary.share_within_tolerance == 0.5 and summary.share_on_tower == 0.25
    assert summary.share["blade"] == 0.25 and sum(summary.share.values()) == pytest.approx(1.0)
    assert summary.median_distance_px == pytest.approx(6.5)
    assert summary.median_angle_deg == pytest.approx(1.5)
    assert summarise_scores([on, near, tower, half], tol_px=3.0).share_within_tolerance == 0.25
    assert summarise_scores([on, near, tower, half], min_coverage=0.5).share_within_tolerance == 0.75
    assert summarise_scores([on, near], tol_deg=1.5).share_within_tolerance == 0.5
