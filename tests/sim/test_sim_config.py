"""Scene config, sampling and turbine geometry (no rendering)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from wtkit.errors import ConfigError
from wtkit.sim import (
    DEFAULT_SCENE_YAML,
    CameraParams,
    SceneConfig,
    SceneParams,
    load_scene_config,
    sample_scene,
)
from wtkit.sim.config import CameraConfig, default_yaml_text, iter_fields
from wtkit.sim.params import hub_position
from wtkit.sim.turbine import PLANFORM_S, REFERENCES, blade_mesh, blended_chord_table, chord_table, planform


def test_default_yaml_loads_to_default_config():
    assert load_scene_config(None) == SceneConfig()
    assert load_scene_config(DEFAULT_SCENE_YAML) == SceneConfig()
    assert DEFAULT_SCENE_YAML.read_text(encoding="utf-8") == default_yaml_text()


def test_every_field_is_documented():
    for name, _default, doc in iter_fields():
        assert doc, name


def test_min_greater_than_max_names_the_field():
    with pytest.raises(ConfigError) as exc:
        load_scene_config(None, {"camera.fov_deg": [90, 40]})
    assert str(exc.value) == "camera.fov_deg: min 90 > max 40 (expected [min, max] with min <= max)"


def test_negative_distance_names_the_field():
    with pytest.raises(ConfigError) as exc:
        load_scene_config(None, {"camera": {"min_distance_m": -5}})
    assert str(exc.value) == "camera.min_distance_m: -5 is below 0 (expected a value >= 0)"
    with pytest.raises(ConfigError, match=r"^camera\.near_m: -1 \(expected a distance > 0 m\)$"):
        CameraConfig(near_m=-1.0)


def test_unknown_key_names_the_field(tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text("camera:\n  fovv_deg: [40, 60]\n", encoding="utf-8")
    with pytest.raises(ConfigError) as exc:
        load_scene_config(path)
    msg = str(exc.value)
    assert msg.startswith("camera.fovv_deg: unknown config key (expected one of: ")
    assert "fov_deg" in msg and "\n" not in msg
    with pytest.raises(ConfigError, match=r"^lighting: unknown config key"):
        load_scene_config(None, {"lighting": {}})


def test_overrides_apply_nested_and_dotted():
    cfg = load_scene_config(None, {"camera.fov_deg": [50, 60], "environment": {"offshore_prob": 1.0}})
    assert cfg.camera.fov_deg == (50.0, 60.0)
    assert cfg.environment.offshore_prob == 1.0
    assert cfg.camera.rotor_px == SceneConfig().camera.rotor_px


def test_sample_scene_is_deterministic_and_serialisable():
    cfg = SceneConfig()
    a = sample_scene(np.random.default_rng([3, 7]), cfg, 640, 480)
    b = sample_scene(np.random.default_rng([3, 7]), cfg, 640, 480)
    c = sample_scene(np.random.default_rng([3, 8]), cfg, 640, 480)
    assert a == b
    assert a != c
    text = json.dumps(a.to_dict())
    assert SceneParams.from_dict(json.loads(text)) == a


def test_sampled_ranges_respect_the_config():
    cfg = load_scene_config(None, {"camera.fov_deg": [45, 50], "turbine.azimuth_deg": [10, 20]})
    for i in range(30):
        prm = sample_scene(np.random.default_rng([1, i]), cfg, 320, 240)
        assert 45 <= prm.camera.fov_deg <= 50
        assert 10 <= prm.turbine.azimuth_deg <= 20
        assert prm.camera.position[2] >= cfg.camera.min_height_m - 1e-9
        for t in prm.distractors:  # distractors keep their distance from the main turbine
            gap = np.linalg.norm(np.asarray(t.base_xyz[:2]))
            assert gap >= cfg.distractors.spacing_rotor_diameters * (
                t.rotor_radius_m + prm.turbine.rotor_radius_m
            )


def test_camera_distance_follows_the_target_rotor_size():
    cfg = load_scene_config(
        None,
        {
            "camera.rotor_px": [200, 200],
            "camera.target_jitter": [0, 0],
            "camera.tower_look_prob": 0.0,
            "camera.min_height_m": 0.0,
        },
    )
    prm = sample_scene(np.random.default_rng(0), cfg, 640, 480)
    cam = prm.camera
    dist = np.linalg.norm(np.asarray(cam.position) - hub_position(prm.turbine))
    assert 2 * prm.turbine.rotor_radius_m * cam.focal_px() / dist == pytest.approx(200.0, rel=1e-6)


@pytest.mark.parametrize("name", sorted(REFERENCES))
def test_planform_peak_matches_the_reference(name):
    table = chord_table(name)
    s = np.linspace(0.0, 1.0, 2001)
    c = planform(s, table)
    ref = REFERENCES[name]
    assert s[np.argmax(c)] == pytest.approx(ref.chord_max[0], abs=1e-3)
    assert 0.2 <= s[np.argmax(c)] <= 0.27
    assert c.max() == pytest.approx(ref.chord_max[1], rel=1e-6)
    np.testing.assert_allclose(planform(PLANFORM_S[:-2], table), ref.chord[:-2], rtol=1e-9)
    assert planform(1.0, table) == pytest.approx(0.15 * ref.chord[-1])  # rounded tip


def test_blend_interpolates_between_references():
    s, c0 = blended_chord_table("nrel5mw")
    _, c1 = blended_chord_table("iea15mw")
    _, cb = blended_chord_table("nrel5mw", "iea15mw", 0.25)
    np.testing.assert_allclose(cb, 0.75 * c0 + 0.25 * c1)


def test_blade_mesh_is_round_at_the_root_and_slender_outboard():
    shape = blade_mesh(61.5, chord_table("nrel5mw"), (13.3, 0.1), 0.0)
    v = shape.mesh.vertices[: shape.mesh.ring_size * shape.mesh.n_rings].reshape(shape.mesh.n_rings, -1, 3)
    root, mid = v[0], v[len(v) // 2]
    root_ext = root[:, :2].max(0) - root[:, :2].min(0)
    assert root_ext[0] == pytest.approx(root_ext[1], rel=0.02)  # circular section
    mid_ext = np.sort(mid[:, :2].max(0) - mid[:, :2].min(0))
    assert mid_ext[0] / mid_ext[1] < 0.4  # thin airfoil
    assert shape.leading_edge.shape == (shape.mesh.n_rings, 3)
    assert np.all(np.diff(shape.leading_edge[:, 2]) > 0)
    n = shape.mesh.normals
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9)


def test_camera_matrices_match_pybullet_and_project_consistently():
    import pybullet as p

    cam = CameraParams(
        position=(100.0, -40.0, 30.0),
        target=(0.0, 0.0, 90.0),
        up=(0.0, 0.0, 1.0),
        fov_deg=55.0,
        width=320,
        height=240,
        near=0.5,
        far=3000.0,
    )
    ref_view = p.computeViewMatrix(cam.position, cam.target, cam.up)
    np.testing.assert_allclose(cam.pybullet_view(), ref_view, atol=1e-5)
    ref_proj = p.computeProjectionMatrixFOV(cam.fov_deg, cam.width / cam.height, cam.near, cam.far)
    np.testing.assert_allclose(cam.pybullet_projection(), ref_proj, rtol=1e-5, atol=1e-6)
    uv, depth = cam.project(np.array([cam.target]))
    np.testing.assert_allclose(uv[0], [160.0, 120.0], atol=1e-9)
    assert depth[0] == pytest.approx(np.linalg.norm(np.subtract(cam.target, cam.position)))
    # K and the view matrix give the same projection as project()
    pt = np.array([20.0, 10.0, 60.0])
    xc = cam.view_matrix() @ np.append(pt, 1.0)
    hom = cam.intrinsics() @ np.array([xc[0], -xc[1], -xc[2]])
    np.testing.assert_allclose(hom[:2] / hom[2], cam.project(pt[None])[0][0], atol=1e-9)


def test_scene_docs_list_every_field():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "scene.md").read_text(encoding="utf-8")
    missing = [name for name, _, _ in iter_fields() if f"`{name}`" not in text]
    assert not missing


def test_silhouette_counts_sample_points_inside_and_outside_the_frame():
    from wtkit.sim.silhouette import SAMPLE_OFFSET, rasterise, rasterise_groups

    assert SAMPLE_OFFSET == (0.0, 1.0)  # pixel (x, y) is sampled at (x, y + 1), as TinyRenderer does

    cam = CameraParams(position=(0.0, 0.0, 0.0), target=(1.0, 0.0, 0.0), width=40, height=30)
    square = np.array([[30.0, 10.0], [50.0, 10.0], [50.0, 20.0], [30.0, 20.0]], np.float32)  # half outside
    sil = rasterise(cam, [square])
    assert sil.box == (30.0, 10.0, 50.0, 20.0)
    assert sil.px == 200
    assert sil.px_in_frame == 100
    thin = np.array(
        [[5.2, 5.0], [25.2, 5.0], [25.2, 5.8], [5.2, 5.8]], np.float32
    )  # covers one row of sample points (y + 1 = 5.0) and columns 6..25
    assert rasterise(cam, [thin]).px == 20
    assert rasterise(cam, []) is None
    # overlapping pieces count once; groups share polygons
    a = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]], np.float32)
    b = a + np.float32(5.0)
    sa, sab = rasterise_groups(cam, [a, b], [[0], [0, 1]])
    assert sa.px == 100 and sab.px == 175 and sab.box == (0.0, 0.0, 15.0, 15.0)
    # a triangle: row y covers columns x < 20 - 2 (y + 1); row -1 (sample y + 1 = 0) lies above the frame
    tri = np.array([[0.0, 0.0], [20.0, 0.0], [0.0, 10.0]], np.float32)
    sil = rasterise(cam, [tri])
    assert sil.px == sum(20 - 2 * (y + 1) for y in range(-1, 9)) == 110
    assert sil.px_in_frame == sum(20 - 2 * (y + 1) for y in range(0, 9)) == 90


def test_haze_blends_towards_the_air_light_with_depth():
    from wtkit.sim.effects import apply_haze

    rgb = np.full((2, 3, 3), 40, np.uint8)
    depth = np.array([[0.0, 1000.0, 1e7], [0.0, 0.0, 0.0]], np.float32)
    mask = np.array([[True, True, True], [False, False, False]])
    air = np.array([200.0, 210.0, 220.0], np.float32)
    apply_haze(rgb, depth, mask, 1e-3, air)
    np.testing.assert_array_equal(rgb[0, 0], [40, 40, 40])
    expected = air + (40 - air) * np.exp(-1.0)
    np.testing.assert_allclose(rgb[0, 1], expected, atol=0.6)
    np.testing.assert_array_equal(rgb[0, 2], [200, 210, 220])
    np.testing.assert_array_equal(rgb[1], 40)
