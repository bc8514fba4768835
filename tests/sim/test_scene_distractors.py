"""Power lines on lattice pylons (unlabelled distractors), blade close-up cameras, fine ground detail, dry land."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from wtkit.errors import ConfigError
from wtkit.sim import SceneParams, Simulator, load_scene_config, sample_scene
from wtkit.sim.params import hub_position
from wtkit.sim.pylons import PylonParams, segments
from wtkit.sim.sampling import look_at_camera
from wtkit.sim.world import blade_rotation

W, H = 160, 120


@pytest.fixture(scope="module")
def cfg():
    return load_scene_config(
        None,
        {"sky.bank_size": 1, "distractors.count": [0, 0], "distractors.occluder_prob": 0.0,
         "environment.offshore_prob": 0.0, "camera.background_prob": 0.0, "effects.enabled": False},
    )


@pytest.fixture(scope="module")
def sim(cfg):
    with Simulator(cfg, W, H) as s:
        yield s


def _line(feet, height=40.0, links=None) -> PylonParams:
    return PylonParams(
        positions_xy=tuple(feet), heading_deg=90.0, height_m=height, base_half_width_m=4.0, arm_levels=(0.7, 0.82),
        arm_half_length_m=(8.0, 6.0), sag=0.03, steel_colour=(0.6, 0.6, 0.6), wire_colour=(0.3, 0.3, 0.3),
        links=tuple([True] * (len(feet) - 1)) if links is None else links,
    )


def _front_of(params: SceneParams, distance_m: float) -> SceneParams:
    """``params`` seen level from ``distance_m`` in front of the rotor, on the +x side of the world."""
    t = dataclasses.replace(params.turbine, yaw_deg=0.0)
    hub = hub_position(t)
    eye = hub + np.array([distance_m, 0.0, 0.0])
    cam = look_at_camera(eye, hub, 0.0, 60.0, W, H, 0.5, 5000.0)
    return dataclasses.replace(params, turbine=t, camera=cam)


def test_default_scene_has_neither_and_keeps_its_serialised_form(cfg):
    prm = sample_scene(np.random.default_rng([4, 0]), cfg, W, H)
    assert cfg.pylons.prob == 0.0 and cfg.camera.blade_closeup_prob == 0.0 and prm.pylons is None
    assert "pylons" not in prm.to_dict()  # manifests of scenes without pylons are what they were


def test_a_power_line_round_trips_and_is_drawn_unlabelled(cfg, sim):
    with_lines = dataclasses.replace(cfg, pylons=dataclasses.replace(cfg.pylons, prob=1.0, distance_m=(80.0, 80.0)))
    drawn = 0
    for k in range(6):
        prm = sample_scene(np.random.default_rng([5, k]), with_lines, W, H)
        assert prm.pylons is not None and len(prm.pylons.positions_xy) >= 1
        back = SceneParams.from_dict(json.loads(json.dumps(prm.to_dict())))
        assert back == prm
        frame = sim.render(prm)
        bare = sim.render(dataclasses.replace(prm, pylons=None))
        assert frame.objects == bare.objects  # no label changes
        np.testing.assert_array_equal(frame.seg, bare.seg)
        drawn += int(np.any(frame.rgb != bare.rgb))
    assert drawn >= 4  # a line 80 m away, in the field of view, shows in most images


def test_pylons_hide_behind_nearer_turbine_parts_and_cover_farther_ones(cfg, sim):
    prm = _front_of(sample_scene(np.random.default_rng([6, 0]), cfg, W, H), 250.0)
    hub = hub_position(prm.turbine)
    body = sim.render(prm).seg >= 0
    assert body.sum() > 200
    # a line across the view 1.5 km behind the turbine: only background pixels change
    behind = sim.render(dataclasses.replace(prm, pylons=_line([(hub[0] - 1500.0, y) for y in (-200.0, 0.0, 200.0)],
                                                             height=400.0)))
    bare = sim.render(prm)
    changed = np.any(behind.rgb != bare.rgb, axis=-1)
    assert changed.any() and not changed[body].any()
    # the same line 60 m in front of the rotor paints over turbine pixels
    front = sim.render(dataclasses.replace(prm, pylons=_line([(hub[0] + 190.0, y) for y in (-150.0, 0.0, 150.0)],
                                                            height=hub[2] + 20.0)))
    assert np.any(front.rgb != bare.rgb, axis=-1)[body].any()


def test_segments_hold_lattice_and_sagging_conductors():
    line = _line([(0.0, 0.0), (0.0, 300.0), (0.0, 600.0)], links=(True, False))
    a, b, width, kind = segments(line)
    steel, wire = kind == 0, kind == 1
    assert a.shape == b.shape and a.shape[1] == 3 and len(width) == len(kind) == len(a)
    per_pylon = steel.sum() / 3
    assert per_pylon == int(per_pylon) and per_pylon > 100
    assert np.all(np.maximum(a[steel, 2], b[steel, 2]) <= 40.0 + 1e-9) and np.all(a[:, 2] >= 0.0)
    # one linked span (the second is cut): earth wire + 2 conductors per side on 2 arm levels
    assert wire.sum() == 5 * 11
    mid = 0.5 * (a[wire] + b[wire])
    lowest = mid[np.argmin(mid[:, 2])]
    assert 100.0 < lowest[1] < 200.0  # the sag is deepest near mid-span
    assert np.all(np.abs(mid[:, 1] - 150.0) < 151.0)


def test_blade_closeups_put_the_camera_metres_from_a_blade(cfg):
    close = dataclasses.replace(cfg, camera=dataclasses.replace(cfg.camera, blade_closeup_prob=1.0,
                                                                blade_closeup_distance_m=(5.0, 15.0)))
    for k in range(8):
        prm = sample_scene(np.random.default_rng([7, k]), close, W, H)
        t = prm.turbine
        eye = np.asarray(prm.camera.position)
        target = np.asarray(prm.camera.target)
        spans = [blade_rotation(t, i)[:, 2] for i in range(3)]
        hub = hub_position(t)
        # the look-at point lies on (or slides along) one blade's span axis, within the rotor
        blade = min(range(3), key=lambda i: np.linalg.norm(np.cross(target - hub, spans[i])))
        assert np.linalg.norm(np.cross(target - hub, spans[blade])) < 1e-6
        assert np.linalg.norm(target - hub) <= 1.11 * t.rotor_radius_m
        # the camera is at most 15 m from that blade's axis (unless lifted to the lowest height)
        assert np.linalg.norm(np.cross(eye - hub, spans[blade])) <= 15.0 + 1e-6 or eye[2] == 2.0


def test_bad_pylon_and_closeup_settings_are_named():
    with pytest.raises(ConfigError, match=r"pylons\.count"):
        load_scene_config(None, {"pylons.count": [1, 3]})
    with pytest.raises(ConfigError, match=r"pylons\.prob"):
        load_scene_config(None, {"pylons.prob": 1.5})
    with pytest.raises(ConfigError, match=r"camera\.blade_closeup_span"):
        load_scene_config(None, {"camera.blade_closeup_span": [0.5, 1.5]})


def test_ground_detail_sharpens_the_land_and_leaves_turbines_and_labels_alone(cfg, sim):
    import cv2

    detailed = dataclasses.replace(cfg, environment=dataclasses.replace(cfg.environment, ground_detail=(1.0, 1.0)))
    prm = sample_scene(np.random.default_rng([8, 0]), detailed, W, H)
    assert prm.ground_detail == 1.0 and "ground_detail" in prm.to_dict()
    assert SceneParams.from_dict(json.loads(json.dumps(prm.to_dict()))) == prm
    assert "ground_detail" not in sample_scene(np.random.default_rng([8, 0]), cfg, W, H).to_dict()
    frame = sim.render(prm)
    bare = sim.render(dataclasses.replace(prm, ground_detail=0.0))
    assert frame.objects == bare.objects
    body = frame.seg >= 0
    np.testing.assert_array_equal(frame.rgb[body], bare.rgb[body])
    land = np.isfinite(frame.depth) & ~body  # the ground's pixels (the sky has no depth)
    grey = [cv2.Laplacian(cv2.cvtColor(f.rgb, cv2.COLOR_RGB2GRAY).astype(np.float32), cv2.CV_32F)
            for f in (frame, bare)]
    assert grey[0][land].var() > 5 * grey[1][land].var()  # the photographs' ground is far sharper than a render's
    sea = dataclasses.replace(prm, ground=dataclasses.replace(prm.ground, offshore=True))
    np.testing.assert_array_equal(sim.render(sea).rgb, sim.render(dataclasses.replace(sea, ground_detail=0.0)).rgb)


def test_dry_land_turns_the_fields_ochre_and_leaves_turbines_labels_and_brightness_alone(cfg, sim):
    import cv2

    dry = dataclasses.replace(cfg, environment=dataclasses.replace(cfg.environment, dry_land=(1.0, 1.0)))
    prm = sample_scene(np.random.default_rng([8, 1]), dry, W, H)
    assert prm.ground.dryness == 1.0 and "dryness" in prm.to_dict()["ground"]
    assert SceneParams.from_dict(json.loads(json.dumps(prm.to_dict()))) == prm
    plain = sample_scene(np.random.default_rng([8, 1]), cfg, W, H)
    assert "dryness" not in plain.to_dict()["ground"]
    assert plain == dataclasses.replace(prm, ground=dataclasses.replace(prm.ground, dryness=0.0))  # drawn last
    frame, bare = sim.render(prm), sim.render(plain)
    assert frame.objects == bare.objects
    body = frame.seg >= 0
    np.testing.assert_array_equal(frame.rgb[body], bare.rgb[body])
    land = np.isfinite(frame.depth) & ~body
    hsv = [cv2.cvtColor(f.rgb, cv2.COLOR_RGB2HSV)[land] for f in (frame, bare)]
    grey = [cv2.cvtColor(f.rgb, cv2.COLOR_RGB2GRAY)[land].astype(np.float64) for f in (frame, bare)]
    assert abs(grey[0].mean() - grey[1].mean()) < 2.0  # luminance kept
    assert np.median(hsv[0][:, 0]) < np.median(hsv[1][:, 0]) - 10  # OpenCV hue: green ~45, ochre ~18 (haze: bluer)
    sea = dataclasses.replace(prm, ground=dataclasses.replace(prm.ground, offshore=True))
    bare_sea = dataclasses.replace(plain, ground=dataclasses.replace(plain.ground, offshore=True))
    np.testing.assert_array_equal(sim.render(sea).rgb, sim.render(bare_sea).rgb)
