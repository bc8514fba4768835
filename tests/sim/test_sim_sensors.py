"""The Simulator's sensor API (body image, main turbine, distances, the drone's body) with real pybullet."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from wtkit.sim import CameraParams, MainTurbine, Simulator, load_scene_config, sample_scene
from wtkit.sim.drone import DroneConfig
from wtkit.sim.params import hub_position
from wtkit.sim.sampling import look_at_camera

W, H = 96, 72


@pytest.fixture(scope="module")
def cfg():
    return load_scene_config(None, {"sky.bank_size": 1, "distractors.count": [0, 0], "distractors.occluder_prob": 0.0})


@pytest.fixture()
def sim(cfg):
    with Simulator(cfg, W, H) as s:
        yield s


def _camera_at(eye, target) -> CameraParams:
    return CameraParams(position=tuple(eye), target=tuple(target), fov_deg=60.0, width=W, height=H, near=0.1, far=500.0)


def test_closest_distance_of_two_spheres_is_centre_distance_minus_radii(sim):
    a = sim.add_drone(DroneConfig(radius_m=0.5), (0.0, 0.0, 50.0), 0.0)
    b = sim.add_drone(DroneConfig(radius_m=1.0), (10.0, 3.0, 52.0), 0.3)
    gap = float(np.linalg.norm([10.0, 3.0, 2.0])) - 1.5
    assert sim.closest_distance(a.body, (b.body,), 50.0) == pytest.approx(gap, abs=1e-6)
    assert sim.closest_distance(b.body, [a.body], 50.0) == pytest.approx(gap, abs=1e-6)
    assert sim.closest_distance(a.body, (b.body,), gap - 0.1) == np.inf  # beyond the query radius
    c = sim.add_drone(DroneConfig(radius_m=0.5), (0.0, 2.0, 50.0), 0.0)
    assert sim.closest_distance(a.body, (b.body, c.body), 50.0) == pytest.approx(1.0, abs=1e-6)  # the nearer one


def test_removed_body_is_gone_from_distances_and_images(sim):
    eye, centre = (0.0, -10.0, 50.0), (0.0, 0.0, 50.0)
    cam = _camera_at(eye, centre)
    a = sim.add_drone(DroneConfig(radius_m=0.5), (30.0, 0.0, 50.0), 0.0)
    b = sim.add_drone(DroneConfig(radius_m=1.5), centre, 0.0)
    seen = sim.body_image(cam)
    assert (seen.seg == b.body).sum() > 100
    front = seen.depth[seen.seg == b.body]
    assert front.min() >= 8.5 - 1e-3 and front.max() <= 10.0 + 0.1  # the near half of a sphere 10 m away
    assert np.isinf(seen.depth[seen.seg < 0]).all()
    sim.remove_body(b.body)
    gone = sim.body_image(cam)
    assert not (gone.seg == b.body).any() and np.isinf(gone.depth).all()
    assert sim.closest_distance(a.body, (b.body,), 100.0) == np.inf


def test_body_image_matches_the_labelled_render(sim, cfg):
    params = sample_scene(np.random.default_rng([3, 0]), cfg, W, H)
    t = params.turbine
    yaw = np.radians(t.yaw_deg)
    hub = hub_position(t)
    eye = hub + 2.5 * t.rotor_radius_m * np.array([np.cos(yaw), np.sin(yaw), 0.0])
    cam = look_at_camera(eye, hub, 0.0, 60.0, W, H, 0.5, 5000.0)
    sim.build(dataclasses.replace(params, camera=cam))
    image = sim.body_image(cam, rgb=True)
    frame = sim.render_view(cam, effects=False)
    assert image.seg.shape == image.depth.shape == (H, W) and image.rgb.shape == (H, W, 3)
    assert image.seg.dtype == np.int32 and image.depth.dtype == np.float32 and image.rgb.dtype == np.uint8
    bodies = image.seg >= 0
    assert bodies.sum() > 100
    turbine_ids = set(sim.turbine_body_ids)
    assert set(np.unique(image.seg[bodies]).tolist()) <= turbine_ids
    assert np.isfinite(image.depth[bodies]).all() and np.isinf(image.depth[~bodies]).all()
    # the same pixels are labelled, at the same depth, as in the full render (ground depth apart)
    assert ((frame.seg >= 0) == bodies).all()
    np.testing.assert_allclose(image.depth[bodies], frame.depth[bodies], rtol=1e-5)
    hub_px = image.seg == sim.main_turbine.body_ids["hub"]
    assert (frame.seg[hub_px] == sim.turbines[0].part_ids["hub"]).all() and hub_px.any()
    assert sim.body_image(cam).rgb is None


def test_main_turbine_is_a_frozen_view_of_turbine_zero(sim, cfg):
    with pytest.raises(RuntimeError, match="build"):
        _ = sim.main_turbine
    for seed in (0, 1):
        sim.build(sample_scene(np.random.default_rng([seed, 0]), cfg, W, H))
        info, main = sim.turbines[0], sim.main_turbine
        assert isinstance(main, MainTurbine)
        np.testing.assert_array_equal(main.hub_xyz, info.hub_xyz)
        np.testing.assert_array_equal(main.base_xyz, info.base_xyz)
        np.testing.assert_array_equal(main.rotor_axis, info.rotor_axis)
        assert main.rotor_radius_m == info.rotor_radius_m and main.pitch_deg == info.params.pitch_deg
        assert dict(main.body_ids) == info.body_ids
        assert main.rotor_body_ids == tuple(info.body_ids[n] for n in ("hub", "blade0", "blade1", "blade2"))
        with pytest.raises(ValueError):
            main.hub_xyz[0] = 0.0  # read-only: the world's turbine cannot be moved through it
        with pytest.raises(dataclasses.FrozenInstanceError):
            main.pitch_deg = 0.0  # type: ignore[misc]
    assert sim.turbine_body_ids == tuple(b for t in sim.turbines for b in t.body_ids.values())


def test_a_drone_flown_into_the_tower_collides(sim, cfg):
    sim.build(sample_scene(np.random.default_rng([0, 0]), cfg, W, H))
    sim.configure_physics(DroneConfig())
    info = sim.turbines[0]
    mid = info.base_xyz + [0.0, 0.0, 0.5 * info.hub_height_m]
    start = mid + [info.tower_base_radius_m + 6.0, 0.0, 0.0]
    drone = sim.add_drone(DroneConfig(), tuple(start), np.pi)
    assert not drone.fly(1.0, sim.turbine_body_ids)  # hovering 6 m from the tower
    drone.move_world(-10.0, 0.0, 0.0, 5.0)  # a set-point inside the tower
    assert drone.fly(4.0, sim.turbine_body_ids)
    assert sim.closest_distance(drone.body, (info.body_ids["tower"],), 5.0) <= 1e-3


def test_the_rl_layer_loads_pybullet_only_when_a_world_is_built():
    code = (
        "import sys\n"
        "import wtkit.rl.env, wtkit.rl.edge_truth, wtkit.rl.edge_score, wtkit.rl.recording, wtkit.rl.sensing\n"
        "import wtkit.sim.drone\n"
        "print('pybullet' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout == "False\n", out.stderr[-2000:]
