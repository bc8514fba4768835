"""Rendering: determinism, labels against the mask, projection, depth, drone views."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from wtkit.errors import ConfigError
from wtkit.sim import CLASS_NAMES, Simulator, load_scene_config, sample_scene
from wtkit.sim.params import hub_position
from wtkit.sim.sampling import look_at_camera

W, H = 160, 120


@pytest.fixture(scope="module")
def cfg():
    return load_scene_config(
        None, {"sky.bank_size": 1, "distractors.count": [0, 0], "distractors.occluder_prob": 0.0}
    )


@pytest.fixture(scope="module")
def sim(cfg):
    with Simulator(cfg, W, H) as s:
        yield s


def frontal(params, distance_factor=3.0, w=W, h=H, fov=60.0):
    """``params`` with a level camera straight in front of the main rotor."""
    t = params.turbine
    hub = hub_position(t)
    yaw = np.radians(t.yaw_deg)
    eye = hub + distance_factor * t.rotor_radius_m * np.array([np.cos(yaw), np.sin(yaw), 0.0])
    cam = look_at_camera(eye, hub, 0.0, fov, w, h, 0.5, 5000.0)
    return dataclasses.replace(params, camera=cam)


def modal_box(seg, part_ids):
    ys, xs = np.nonzero(np.isin(seg, part_ids))
    return xs.min(), ys.min(), xs.max() + 1, ys.max() + 1, len(xs)


def test_render_is_deterministic_with_all_effects(cfg):
    loud = dataclasses.replace(
        cfg,
        effects=dataclasses.replace(
            cfg.effects,
            motion_blur_prob=1.0,
            iso_noise_prob=1.0,
            gauss_noise_prob=1.0,
            colour_jitter_prob=1.0,
            jpeg_prob=1.0,
        ),
    )
    prm = sample_scene(np.random.default_rng([0, 1]), loud, W, H)
    with Simulator(loud, W, H) as a:
        f1 = a.render(prm)
        f2 = a.render(prm)
        other = a.render(dataclasses.replace(prm, effects_seed=prm.effects_seed + 1))
    with Simulator(loud, W, H) as b:
        f3 = b.render(prm)
    assert f1.rgb.dtype == np.uint8 and f1.rgb.shape == (H, W, 3)
    assert f1.depth.dtype == np.float32 and f1.seg.dtype == np.int32
    for f in (f2, f3):
        assert f.rgb.tobytes() == f1.rgb.tobytes()
        assert f.depth.tobytes() == f1.depth.tobytes()
        assert f.seg.tobytes() == f1.seg.tobytes()
        assert f.objects == f1.objects
    assert other.rgb.tobytes() != f1.rgb.tobytes()  # the effects seed matters
    assert other.seg.tobytes() == f1.seg.tobytes()


def test_frontal_view_labels_agree_with_the_mask(sim, cfg):
    prm = frontal(sample_scene(np.random.default_rng([0, 2]), cfg, W, H))
    frame = sim.render(prm)
    objs = {(o.category, o.blade): o for o in frame.objects if o.turbine == 0}
    assert set(objs) == {("rotor", None), ("blade", 0), ("blade", 1), ("blade", 2), ("tower", None)}
    rotor = objs[("rotor", None)]
    info = sim.turbines[0]
    assert rotor.part_ids == tuple(info.part_ids[n] for n in ("hub", "blade0", "blade1", "blade2"))
    assert set(rotor.part_ids) <= set(np.unique(frame.seg).tolist())
    assert info.part_ids["nacelle"] not in {p for o in frame.objects for p in o.part_ids}
    for o in objs.values():
        assert CLASS_NAMES[o.class_id] == o.category
        x1, y1, x2, y2, n = modal_box(frame.seg, o.part_ids)
        ax1, ay1, ax2, ay2 = o.amodal_box
        assert ax1 - 1 <= x1 and ay1 - 1 <= y1 and x2 <= ax2 + 1 and y2 <= ay2 + 1, o
        assert n <= o.amodal_px_in_frame  # the silhouette samples pixels where the renderer does
        assert o.amodal_px_in_frame <= o.amodal_px
    # unoccluded blades: silhouette area matches the rendered mask
    for k in range(3):
        o = objs[("blade", k)]
        visible = modal_box(frame.seg, o.part_ids)[4]
        assert abs(visible - o.amodal_px_in_frame) <= 0.1 * o.amodal_px_in_frame + 3


def test_unoccluded_untruncated_rotor_has_visibility_near_one():
    cfg = load_scene_config(None, {"distractors.count": [0, 0], "distractors.occluder_prob": 0.0})
    w, h = 320, 240
    with Simulator(cfg, w, h) as s:
        for i in range(4):
            # seen from the front nothing stands before the rotor (hub + blades)
            prm = frontal(sample_scene(np.random.default_rng([1, i]), cfg, w, h), 3.0, w, h)
            frame = s.render(prm)
            rotor = next(o for o in frame.objects if o.turbine == 0 and o.category == "rotor")
            assert rotor.amodal_px == rotor.amodal_px_in_frame > 150  # untruncated
            visible = modal_box(frame.seg, rotor.part_ids)[4]
            assert 0.9 <= visible / rotor.amodal_px <= 1.0


def test_silhouette_samples_pixels_like_the_renderer(sim, cfg):
    from wtkit.sim.silhouette import coverage_mask, hulls

    prm = frontal(sample_scene(np.random.default_rng([0, 2]), cfg, W, H), distance_factor=2.0)
    frame = sim.render(prm)
    geo = sim._turbine_geometry(0)
    uv, depth = prm.camera.project(geo.vertices)
    tower = hulls(uv.astype(np.float32), depth, geo.pieces["tower"], prm.camera.near)
    mask = coverage_mask(prm.camera, tower)
    rendered = frame.seg == sim.turbines[0].part_ids["tower"]
    assert rendered.sum() > 100
    assert not (rendered & ~mask).any()  # no rendered tower pixel outside the silhouette
    # pixel centres instead of the renderer's sample point would miss part of the tower's edge
    assert (rendered & ~coverage_mask(prm.camera, tower, (0.5, 0.5))).any()


def test_background_images_show_no_turbine():
    cfg = load_scene_config(None, {"camera.background_prob": 1.0, "effects.enabled": False})
    with Simulator(cfg, W, H) as s:
        for i in range(6):
            prm = sample_scene(np.random.default_rng([0, i]), cfg, W, H)
            frame = s.render(prm)
            assert frame.objects == []
            assert (frame.seg == -1).all()
    # the draw comes last: everything but the camera is the same as without background images
    plain = sample_scene(np.random.default_rng([0, 0]), load_scene_config(None), W, H)
    other = sample_scene(np.random.default_rng([0, 0]), cfg, W, H)
    assert other.turbines == plain.turbines and other.effects_seed == plain.effects_seed
    assert other.camera != plain.camera


def test_simulator_prints_nothing(tmp_path):
    import subprocess
    import sys

    code = (
        "from wtkit.sim import Simulator, load_scene_config\n"
        "s = Simulator(load_scene_config(None), 32, 24)\n"
        "s.close()\n"
        "import sys; print(sorted(m for m in ('torch', 'pybullet', 'albumentations') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stderr == ""
    assert out.stdout == "['albumentations', 'pybullet']\n"  # the banner is gone; torch not imported


def test_truncated_rotor_reports_pixels_outside_the_frame(sim, cfg):
    prm = frontal(sample_scene(np.random.default_rng([0, 3]), cfg, W, H), distance_factor=0.9)
    frame = sim.render(prm)
    rotor = next(o for o in frame.objects if o.turbine == 0 and o.category == "rotor")
    x1, y1, x2, y2 = rotor.amodal_box
    assert x1 < 0 or y1 < 0 or x2 > W or y2 > H
    assert rotor.amodal_px > rotor.amodal_px_in_frame > 0


def test_hub_projects_onto_its_mask_and_depth(sim, cfg):
    prm = frontal(sample_scene(np.random.default_rng([0, 4]), cfg, W, H), distance_factor=2.0)
    sim.build(prm)
    frame = sim.render_view(prm.camera, effects=False)
    info = sim.turbines[0]
    uv, z = prm.camera.project(info.hub_xyz[None])
    col, row = int(uv[0, 0]), int(uv[0, 1])
    assert info.part_ids["hub"] in frame.seg[row - 2 : row + 3, col - 2 : col + 3]
    # the spinner nose lies in front of the rotor apex by less than 8 m
    assert z[0] - 8.0 <= frame.depth[row, col] <= z[0] + 0.5


def test_sky_and_ground_conventions(sim, cfg):
    prm = frontal(sample_scene(np.random.default_rng([0, 5]), cfg, W, H))
    frame = sim.render(prm)
    sky = frame.seg[0] == -1  # the camera looks level: the top row is sky or turbine
    assert np.isinf(frame.depth[0][sky]).all()
    bottom = frame.seg[-1] == -1  # the bottom row sees the ground or sea: finite depth
    assert np.isfinite(frame.depth[-1][bottom]).all()
    cam = prm.camera
    assert (frame.depth[-1][bottom] > 0).all()
    assert set(frame.timings) >= {"build", "render", "post", "labels", "effects", "total"}
    assert cam == frame.camera


def test_drone_view_near_the_tower(sim, cfg):
    prm = sample_scene(np.random.default_rng([0, 6]), cfg, W, H)
    sim.build(prm)
    info = sim.turbines[0]
    target = info.base_xyz + [0.0, 0.0, 0.5 * info.hub_height_m]
    eye = target + [info.tower_base_radius_m + 8.0, 0.0, 0.0]
    cam = look_at_camera(eye, target, 0.0, 90.0, 320, 240, 0.1, 500.0)
    frame = sim.render_view(cam)
    assert frame.rgb.shape == (240, 320, 3)
    tower = frame.seg == info.part_ids["tower"]
    assert tower.mean() > 0.1
    d = frame.depth[tower]
    # the surface is 8 m away where the tower is widest, a little more where it has tapered
    assert 7.9 <= d.min() <= 8.3 + info.tower_base_radius_m - info.tower_top_radius_m
    assert d.max() < 8.0 + 2 * info.tower_base_radius_m
    assert np.linalg.norm(info.rotor_axis) == pytest.approx(1.0)
    tips = np.array([b.tip_xyz for b in info.blades])
    np.testing.assert_allclose(
        np.linalg.norm(tips - info.hub_xyz, axis=1), info.rotor_radius_m * np.ones(3), rtol=0.03
    )


def test_collision_shapes_exist_for_the_drone(sim, cfg):
    import pybullet as p

    prm = sample_scene(np.random.default_rng([0, 7]), cfg, W, H)
    sim.build(prm)
    info = sim.turbines[0]
    hub = info.hub_xyz
    start = hub + 3 * info.rotor_radius_m * info.rotor_axis
    hit = p.rayTest(start.tolist(), hub.tolist(), physicsClientId=sim.client)[0]
    assert hit[0] in set(info.body_ids.values())
    mid = info.base_xyz + [0.0, 0.0, 0.4 * info.hub_height_m]
    hit = p.rayTest((mid + [50.0, 0, 0]).tolist(), mid.tolist(), physicsClientId=sim.client)[0]
    assert hit[0] == info.body_ids["tower"]


def test_bad_image_size_is_a_config_error(cfg):
    with pytest.raises(ConfigError, match="image size: 0x10"):
        Simulator(cfg, 0, 10)


def test_rebuilding_reuses_a_bounded_shape_library(sim, cfg):
    from wtkit.sim.world import unit_shape

    unit_shape.cache_clear()  # the library is per process: count only what these scenes need
    for i in range(25):
        sim.build(sample_scene(np.random.default_rng([5, i]), cfg, W, H))
    # 3 references x (1 + 2 blends x 3 weights) blades, 2 tower tapers, tp, nacelle, hub; 2 levels of detail
    assert unit_shape.cache_info().currsize <= 2 * (3 * 7 + 2 + 3)


def test_ground_shadows_darken_only_the_ground(cfg):
    sunny = dataclasses.replace(cfg, effects=dataclasses.replace(cfg.effects, enabled=False))
    flat = dataclasses.replace(sunny, light=dataclasses.replace(sunny.light, ground_shadows=False))
    base = sample_scene(np.random.default_rng([0, 9]), sunny, W, H)
    prm = dataclasses.replace(
        frontal(base, distance_factor=4.0),
        sky=dataclasses.replace(base.sky, kind="clear"),
        ground=dataclasses.replace(base.ground, offshore=False),
        light=dataclasses.replace(base.light, direction=(0.0, 0.0, 1.0), sun_elevation_deg=90.0),
    )
    # look down at the tower base so the shadow under the rotor (sun overhead) is in view
    t = prm.turbine
    eye = np.asarray(prm.camera.position) + [0.0, 0.0, 2 * t.hub_height_m]
    prm = dataclasses.replace(
        prm, camera=look_at_camera(eye, np.asarray(t.base_xyz), 0.0, 60.0, W, H, 0.5, 5000.0)
    )
    with Simulator(sunny, W, H) as a, Simulator(flat, W, H) as b:
        lit, plain = a.render(prm), b.render(prm)
    diff = plain.rgb.astype(int).sum(-1) - lit.rgb.astype(int).sum(-1)
    assert (diff[lit.seg >= 0] == 0).all()  # turbine pixels untouched
    assert (diff >= 0).all() and (diff > 30).sum() > 10  # some ground got darker, none brighter
