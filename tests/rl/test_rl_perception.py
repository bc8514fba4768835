"""Perception steps (depth crop, edge detection on a synthetic depth image) and the observation encoding."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from wtkit.rl.config import EdgeConfig
from wtkit.rl.leading_edge import detect_leading_edge
from wtkit.rl.observation import OBS_DIM, ObsScales, encode_observation
from wtkit.rl.perception import Percept, closest_in_box, downsample_depth, mask_box, perceive, upsample_depth
from wtkit.rl.tracker import RotorTracker, best_rotor_detection
from wtkit.sim.drone import Kinematics

FAR = 400.0


def _point_line_distance(px, py, x1, y1, x2, y2):
    return abs((x2 - x1) * (y1 - py) - (x1 - px) * (y2 - y1)) / math.hypot(x2 - x1, y2 - y1)


def _blade_depth(w=320, h=240):
    """Sky (inf) with a slanted blade band at 25 m and a vertical tower at 40 m (behind the near layer)."""
    depth = np.full((h, w), np.inf, dtype=np.float32)
    a, b = (20.0, 200.0), (300.0, 80.0)  # lower (leading) edge of the band
    nx, ny = 0.0, -28.0  # the band extends 28 px upwards from that edge
    band = np.array([a, b, (b[0] + nx, b[1] + ny), (a[0] + nx, a[1] + ny)], dtype=np.int32)
    tower = np.array([(150, 0), (170, 0), (170, 239), (150, 239)], dtype=np.int32)
    layer = np.zeros((h, w), np.uint8)
    cv2.fillPoly(layer, [tower], 2)
    cv2.fillPoly(layer, [band], 1)
    depth[layer == 2] = 40.0
    depth[layer == 1] = 25.0
    return depth, (a, b), ((a[0] + nx, a[1] + ny), (b[0] + nx, b[1] + ny))


def test_edge_detection_finds_the_blade_edge_not_the_tower():
    depth, lower, upper = _blade_depth()
    line = detect_leading_edge(upsample_depth(depth, 320, 240, FAR), 25.0, EdgeConfig(), FAR)
    assert line is not None
    x1, y1, x2, y2 = line
    # the line lies on one of the band's two long edges (within 3 px) ...
    on = [
        max(_point_line_distance(x1, y1, *e[0], *e[1]), _point_line_distance(x2, y2, *e[0], *e[1]))
        for e in (lower, upper)
    ]
    assert min(on) < 3.0
    # ... covers most of it, and is not the (longer, vertical) tower edge
    assert math.hypot(x2 - x1, y2 - y1) > 0.6 * math.hypot(280, 120)
    assert abs(x2 - x1) > 100


def test_edge_detection_sky_and_vertical_filter():
    sky = np.full((120, 160), FAR, dtype=np.float32)
    assert detect_leading_edge(sky, None, EdgeConfig(), FAR) is None
    tower = sky.copy()
    tower[:, 70:90] = 30.0
    x1, y1, x2, y2 = detect_leading_edge(tower, 30.0, EdgeConfig(), FAR)
    assert abs(x1 - x2) <= 2 and abs(y2 - y1) > 100 and min(abs(x1 - 70), abs(x1 - 89)) <= 2
    # the authors' filter drops near-vertical lines
    assert detect_leading_edge(tower, 30.0, EdgeConfig(reject_vertical_deg=10.0), FAR) is None


def test_depth_resampling_and_closest_point():
    d = np.array([[10.0, np.inf], [20.0, 30.0]], dtype=np.float32)
    up = upsample_depth(d, 4, 4, FAR)
    assert up.shape == (4, 4) and np.isfinite(up).all()
    assert up[0, 0] == pytest.approx(10.0) and up[3, 3] == pytest.approx(30.0)
    assert up.max() <= FAR
    down = downsample_depth(np.full((8, 8), 12.0, np.float32), 2, 2, FAR)
    assert down.shape == (2, 2) and np.allclose(down, 12.0)
    full = np.full((10, 10), FAR, np.float32)
    full[6, 7] = 42.0
    assert closest_in_box(full, (5, 5, 9, 9), FAR) == pytest.approx(42.0)
    assert closest_in_box(full, (0, 0, 5, 5), FAR) is None  # only sky in the box


def test_mask_box_pixel_edges_and_scaling():
    m = np.zeros((6, 8), bool)
    m[2, 3] = True
    assert mask_box(m) == (3.0, 2.0, 4.0, 3.0)
    m[4, 6] = True
    assert mask_box(m, 2.0, 2.0) == (6.0, 4.0, 14.0, 10.0)
    assert mask_box(np.zeros((3, 3), bool)) is None


def test_best_rotor_detection_picks_most_confident_rotor():
    xyxy = np.array([[0, 0, 10, 10], [5, 5, 20, 20], [1, 1, 2, 2]], np.float32)
    conf = np.array([0.4, 0.9, 0.95], np.float32)
    cls = np.array([0, 0, 1])
    box, c = best_rotor_detection(xyxy, conf, cls)
    assert box == (5.0, 5.0, 20.0, 20.0) and c == pytest.approx(0.9)
    assert best_rotor_detection(xyxy[:0], conf[:0], cls[:0]) is None
    assert best_rotor_detection(xyxy[2:], conf[2:], cls[2:]) is None


def _dets(*rows):
    """Detections from (x0, y0, x1, y1, conf, cls) rows."""
    a = np.array(rows, dtype=np.float32).reshape(-1, 6)
    return a[:, :4], a[:, 4], a[:, 5].astype(int)


def test_tracker_acquires_the_most_confident_rotor_and_ignores_other_classes():
    t = RotorTracker(acquire_conf=0.25, keep_conf=0.1, min_iou=0.1, focal_px=160.0)
    assert t.update(*_dets((0, 0, 50, 50, 0.2, 0), (60, 60, 90, 90, 0.99, 1))) is None  # too weak / a blade
    assert t.box is None and t.misses == 1
    box, conf = t.update(*_dets((0, 0, 50, 50, 0.4, 0), (100, 100, 140, 140, 0.7, 0)))
    assert box == (100.0, 100.0, 140.0, 140.0) and conf == pytest.approx(0.7)
    assert t.misses == 0


def test_tracker_keeps_the_target_when_a_background_turbine_scores_higher():
    t = RotorTracker(acquire_conf=0.25, keep_conf=0.1, min_iou=0.1, focal_px=160.0)
    t.update(*_dets((100, 60, 220, 180, 0.8, 0), (250, 100, 270, 120, 0.5, 0)))
    # next frame: the target is weak (0.15 < acquire, >= keep), the distractor strong
    box, conf = t.update(*_dets((250, 100, 270, 120, 0.9, 0), (104, 58, 226, 184, 0.15, 0)))
    assert box == (104.0, 58.0, 226.0, 184.0) and conf == pytest.approx(0.15)
    # below keep_conf the target is missed, and the distractor is still not taken
    assert t.update(*_dets((250, 100, 270, 120, 0.9, 0), (104, 58, 226, 184, 0.05, 0))) is None
    assert t.misses == 1


def test_tracker_predicts_the_box_from_the_drones_turn_and_climb():
    f = 160.0
    t = RotorTracker(acquire_conf=0.25, keep_conf=0.1, min_iou=0.1, focal_px=f)
    t.update(*_dets((150, 110, 170, 130, 0.9, 0)))  # a distant 20 px rotor
    t.set_depth(100.0)
    yaw = math.radians(10.0)  # a turn to the left moves the scene right by f tan(10 deg) = 28.2 px
    assert t.predicted(yaw, 0.0) == pytest.approx((150 + f * math.tan(yaw), 110, 170 + f * math.tan(yaw), 130))
    assert t.predicted(0.0, 8.0) == pytest.approx((150, 110 + f * 8 / 100, 170, 130 + f * 8 / 100))
    moved = (150 + 28.2, 110, 170 + 28.2, 130, 0.6, 0)
    # without the ego-motion the 20 px box no longer overlaps its old place: a miss
    untracked = RotorTracker(acquire_conf=0.25, keep_conf=0.1, min_iou=0.1, focal_px=f)
    untracked.update(*_dets((150, 110, 170, 130, 0.9, 0)))
    assert untracked.update(*_dets(moved)) is None
    box, _ = t.update(*_dets(moved), yaw_change_rad=yaw)
    assert box == pytest.approx(moved[:4], abs=1e-4)


def test_tracker_coasts_through_a_miss_and_reassociates():
    t = RotorTracker(acquire_conf=0.25, keep_conf=0.1, min_iou=0.1, focal_px=160.0)
    t.update(*_dets((100, 100, 140, 140, 0.9, 0)))
    yaw = math.radians(5.0)
    assert t.update(*_dets(), yaw_change_rad=yaw) is None  # nothing detected
    assert t.misses == 1
    dx = 160.0 * math.tan(yaw)
    assert t.box == pytest.approx((100 + dx, 100, 140 + dx, 140))  # coasting on the prediction
    box, _ = t.update(*_dets((100 + 2 * dx, 100, 140 + 2 * dx, 140, 0.3, 0)), yaw_change_rad=yaw)
    assert box[0] == pytest.approx(100 + 2 * dx, abs=1e-4) and t.misses == 0
    t.reset()
    assert t.box is None and t.misses == 0


def test_perceive_crops_depth_to_box():
    d = np.full((60, 80), np.inf, np.float32)
    d[20:40, 30:50] = 55.0
    d[0:5, 0:5] = 5.0  # something near outside the box
    p = perceive((120, 80, 200, 160), 0.8, d, 320, 240, EdgeConfig(), FAR)
    assert p.detected and p.confidence == pytest.approx(0.8)
    assert p.closest_m == pytest.approx(55.0, abs=1e-3)
    none = perceive(None, 0.0, d, 320, 240, EdgeConfig(), FAR)
    assert not none.detected and none.closest_m is None and none.edge is None


def _scales():
    return ObsScales(200.0, 6.0, 3.0, math.radians(30), math.radians(45), 30)


def test_observation_encoding_values_and_bounds():
    p = Percept(True, 0.7, (80.0, 60.0, 240.0, 180.0), 50.0, (0.0, 120.0, 320.0, 120.0), 320, 240)
    kin = Kinematics((110.0, 5.0, 95.0), (3.0, 0.0, -1.5), (0.0, 0.1, math.pi / 2), 0.2)
    obs = encode_observation(p, kin, home_xyz=(100.0, 5.0, 90.0), home_yaw=math.pi / 2, step=15, s=_scales())
    assert obs.shape == (OBS_DIM,) and obs.dtype == np.float32
    assert obs[0] == 1.0 and obs[1] == pytest.approx(0.7)
    assert obs[2:6] == pytest.approx([-0.5, -0.5, 0.5, 0.5])
    assert obs[6:8] == pytest.approx([0.0, 0.0], abs=1e-7)
    assert obs[8:10] == pytest.approx([0.5, 0.5])
    assert obs[10] == pytest.approx(0.25)
    assert obs[11] == 1.0 and obs[16:19] == pytest.approx([0.0, 0.0, 1.0], abs=1e-7)
    # home heading is +y: the 10 m displacement along +x is 10 m to the right (y = -10 / 200)
    assert obs[19:23] == pytest.approx([0.0, -0.05, 0.025, 95.0 / 200.0], abs=1e-6)
    assert obs[23:26] == pytest.approx([0.0, -0.5, -0.5], abs=1e-6)
    assert obs[28:30] == pytest.approx([0.0, 1.0], abs=1e-6)
    assert obs[31] == pytest.approx(0.5)
    lost = Percept(False, 0.0, None, None, None, 320, 240)
    far = Kinematics((5000.0, 0.0, 900.0), (50.0, 0.0, 0.0), (1.0, -1.0, 0.0), 9.0)
    o = encode_observation(lost, far, (0.0, 0.0, 0.0), 0.0, 30, _scales())
    assert np.all(o >= -1.0) and np.all(o <= 1.0)
    assert o[0] == 0.0 and o[10] == 1.0 and o[11] == 0.0


# --- the leading edge on blade pixels ------------------------------------------------------------


def _blade_and_tower_frame(w=320, h=240):
    """A horizontal blade pointing right from a hub at (60, 100), 30 px wide and 120 px long, at 25 m;
    a tower below the hub at 27 m (inside the near layer) whose straight outline (140 px) is longer."""
    depth = np.full((h, w), np.inf, dtype=np.float32)
    depth[100:240, 45:75] = 27.0  # tower: x 45..74, from the hub down to the image bottom
    depth[85:115, 60:180] = 25.0  # blade: y 85..114 (upper outline y=85, lower y=114)
    blade = np.full((h, w), -1, np.int8)
    blade[85:115, 60:180] = 0
    return upsample_depth(depth, w, h, FAR), blade, (60.0, 100.0)


def test_the_tower_as_longest_near_line_cannot_supply_the_edge():
    from wtkit.rl.leading_edge import blade_regions_from_mask

    depth, blade, hub = _blade_and_tower_frame()
    cfg = EdgeConfig()
    # the earlier search (any near-layer silhouette) takes the tower's outline ...
    x1, y1, x2, y2 = detect_leading_edge(depth, 25.0, cfg, FAR)
    assert abs(x2 - x1) <= 3 and abs(y2 - y1) > 100
    # ... the blade-pixel search gives the blade's leading edge: the rotor turns clockwise seen from
    # the front, a blade pointing right moves down, its lower outline leads
    regions = blade_regions_from_mask(blade, 320, 240, cfg.region_pad_px)
    x1, y1, x2, y2 = detect_leading_edge(depth, 25.0, cfg, FAR, regions, hub)
    assert abs(y1 - 114) <= 2 and abs(y2 - 114) <= 2 and x2 - x1 > 80


def test_leading_and_trailing_edges_follow_the_sense_of_rotation():
    from wtkit.rl.leading_edge import blade_regions_from_mask, edge_kind

    depth, blade, _ = _blade_and_tower_frame()
    cfg = EdgeConfig()
    regions = blade_regions_from_mask(blade, 320, 240, cfg.region_pad_px)
    # seen with the hub at the right end the same band is a blade pointing left, which moves up:
    # its upper outline leads
    x1, y1, x2, y2 = detect_leading_edge(depth, 25.0, cfg, FAR, regions, (180.0, 100.0))
    assert abs(y1 - 85) <= 2 and abs(y2 - 85) <= 2
    # the classification itself: material below a rightward blade's lower outline is behind it
    lower = (60.0, 114.0, 180.0, 114.0)  # direction +x, left normal (-dy, dx) = (0, +1): downwards
    assert edge_kind(lower, +1, (60.0, 100.0)) == "trailing"  # material below: the blade is below it
    assert edge_kind(lower, -1, (60.0, 100.0)) == "leading"
    assert edge_kind(lower, -1, (180.0, 100.0)) == "trailing"
    assert edge_kind((100.0, 40.0, 100.0, 160.0), -1, (60.0, 100.0), radial_tol_deg=30.0) == "other"  # across the span
    # no trailing edge passes: with leading_only off either outline may be returned
    free = detect_leading_edge(depth, 25.0, EdgeConfig(leading_only=False), FAR, regions, (60.0, 100.0))
    assert free is not None and min(abs(free[1] - 85), abs(free[1] - 114)) <= 2


def test_occluding_edges_mark_depth_steps_not_smooth_surfaces():
    from wtkit.rl.leading_edge import occluding_edges

    d = np.full((60, 80), 100.0, np.float32)
    d[:, 30:50] = 20.0 + 0.5 * np.abs(np.arange(30, 50) - 40)  # a round tower: smooth depth across it
    e = occluding_edges(d, 2.0, 0.05) > 0
    cols = np.flatnonzero(e.any(axis=0))
    assert set(cols) == {30, 49}  # only its two outlines, on the near side
    assert not e[:, 31:49].any()


def test_blade_boxes_of_the_tracked_rotor_minus_towers_and_the_hub_where_they_meet():
    from wtkit.rl.leading_edge import blade_regions_from_boxes
    from wtkit.rl.tracker import hub_from_blade_boxes, rotor_blades

    rotor = (50.0, 20.0, 250.0, 220.0)
    xyxy = np.array(
        [
            [150, 30, 240, 120],  # blade up-right of the hub (150, 120)
            [60, 120, 150, 200],  # blade down-left
            [260, 30, 310, 90],  # a blade of another turbine, outside the rotor box
            [140, 120, 160, 239],  # tower
            [150, 30, 240, 120],  # the first blade again, too weak
        ],
        np.float64,
    )
    conf = np.array([0.8, 0.6, 0.9, 0.7, 0.05])
    cls = np.array([1, 1, 1, 2, 1])
    mine = rotor_blades(rotor, xyxy, conf, cls, blade_class=1, min_conf=0.1, min_overlap=0.7)
    assert list(mine) == [0, 1]
    assert hub_from_blade_boxes(xyxy[mine], rotor) == (150.0, 120.0)
    assert hub_from_blade_boxes(xyxy[mine][:1], rotor) == (150.0, 120.0)  # one blade: the rotor box centre
    regions = blade_regions_from_boxes(xyxy[mine], xyxy[3:4], 320, 240, pad_px=2)
    assert len(regions) == 2 and regions[0][50, 200] and regions[1][150, 100]
    assert not regions[1][150, 145]  # the tower box is cut out of the blade box
    assert not regions[0][100, 280]


def test_a_feathered_blade_s_leading_edge_is_its_centre_line():
    from wtkit.rl.leading_edge import blade_regions_from_mask

    depth, blade, hub = _blade_and_tower_frame()
    regions = blade_regions_from_mask(blade, 320, 240, 0)
    x1, y1, x2, y2 = detect_leading_edge(depth, 25.0, EdgeConfig(), FAR, regions, hub, feathered=True)
    assert abs(0.5 * (y1 + y2) - 100.0) <= 1.5 and x2 - x1 > 100
