"""The inspection environment: gymnasium/SB3 checkers, seeded determinism, collisions, yolo wiring."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import wtkit.rl  # noqa: F401  (registers the env)
from wtkit.errors import ConfigError
from wtkit.rl import ENV_ID

SMALL = {"width": 160, "height": 120, "depth_width": 80, "depth_height": 60}


def _make(**overrides):
    return gymnasium.make(ENV_ID, perception="oracle", config={**SMALL, **overrides})


def test_check_env_oracle():
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = _make()
    gym_check(env.unwrapped)
    sb3_check(env.unwrapped, warn=True)
    env.close()


def _rollout(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.stack(out), np.array(rewards), info


def test_seeded_episodes_are_deterministic_and_differ_between_seeds():
    actions = [0, 2, 4, 0, 3, 5, 6, 0]
    a = _make()
    b = _make()
    oa, ra, ia = _rollout(a, 7, actions)
    ob, rb, ib = _rollout(b, 7, actions)
    np.testing.assert_array_equal(oa, ob)
    np.testing.assert_array_equal(ra, rb)
    np.testing.assert_array_equal(ia["position"], ib["position"])
    oc, _, _ = _rollout(b, 8, actions)
    assert not np.array_equal(oa[0], oc[0])
    # the second episode of a stream is a new scene, and reproducible
    a.reset(seed=7)
    first = a.reset()[0]
    b.reset(seed=7)
    assert np.array_equal(b.reset()[0], first) and not np.array_equal(first, oa[0])
    for obs in (*oa, *oc):
        assert a.observation_space.contains(obs)
    a.close()
    b.close()


def test_seek_episode_starts_that_episode_of_the_stream():
    a, b = _make(), _make()
    assert a.unwrapped.next_episode is None
    a.reset(seed=7)
    assert a.unwrapped.next_episode == (7, 1)
    a.reset()
    third, info = a.reset()
    assert info["episode_seed"] == (7, 2)
    b.unwrapped.seek_episode(7, 2)
    assert b.unwrapped.next_episode == (7, 2)
    obs, info = b.reset()
    np.testing.assert_array_equal(obs, third)
    assert info["episode_seed"] == (7, 2) and b.unwrapped.next_episode == (7, 3)
    # the episodes after it follow on, and a seed still starts its stream at 0
    np.testing.assert_array_equal(b.reset()[0], a.reset()[0])
    b.reset(seed=7)
    assert b.unwrapped.next_episode == (7, 1)
    with pytest.raises(ValueError, match="seek_episode"):
        b.unwrapped.seek_episode(7, -1)
    a.close()
    b.close()


def test_trajectory_recorder_seek_episode_renumbers_the_recorded_episodes(tmp_path):
    import json

    from wtkit.rl.recording import TrajectoryRecorder

    path = tmp_path / "trajectories.jsonl"
    env = TrajectoryRecorder(_make(max_steps=2), path, every=2)
    assert env.episode == -1

    def fly(seed=None):
        env.reset(seed=seed)
        while not any(env.step(6)[2:4]):  # hover to the end of the episode
            pass

    env.seek_episode(3)
    fly(seed=0)
    assert env.episode == 3
    assert not path.exists()  # episode 3 is not one of every 2nd
    fly()
    assert env.episode == 4
    assert [json.loads(line)["episode"] for line in path.read_text().splitlines()] == [4]
    with pytest.raises(ValueError, match="seek_episode"):
        env.seek_episode(-1)
    env.close()


def test_flying_into_the_hub_collides_and_terminates():
    env = _make(
        start_distance_m=(40.0, 40.0),
        start_bearing_deg=(0.0, 0.0),
        start_height_offset_m=(0.0, 0.0),
        start_yaw_error_deg=(0.0, 0.0),
        success_termination=False,
        wind={"mean_speed_mps": (0.0, 0.0), "gust_sigma_mps": 0.0},
    )
    env.reset(seed=3)
    for step in range(1, 16):  # noqa: B007  (step is checked after the loop)
        obs, r, terminated, truncated, info = env.step(0)  # forward
        if terminated:
            break
    assert terminated and not truncated
    assert info["collided"] and r == -100.0
    assert info["reward_terms"]["collision"] == -100.0
    assert info["is_success"] is False
    assert step <= 12
    env.close()


def test_hover_episode_truncates_at_the_cap_with_reward_terms():
    env = _make(max_steps=3, success_termination=False, wind={"mean_speed_mps": (0.0, 0.0), "gust_sigma_mps": 0.0})
    obs, info = env.reset(seed=1)
    d0 = info["distance_m"]
    for _ in range(3):
        obs, r, terminated, truncated, info = env.step(6)  # hover
        assert not terminated
        terms = info["reward_terms"]
        assert r == pytest.approx(terms["total"])
        assert r == pytest.approx(
            terms["w1"] * terms["r_nav"]
            + terms["w2"] * terms["r_insp"]
            + terms["pose_bonus"]
            + terms["too_close"]
            + terms["step_cost"]
            + terms["lost_target"]
        )
    assert truncated and "is_success" in info
    assert abs(info["distance_m"] - d0) < 1.0  # position hold


def test_bad_arguments_raise_config_errors(tmp_path, monkeypatch):
    with pytest.raises(ConfigError, match="perception"):
        gymnasium.make(ENV_ID, perception="lidar")
    monkeypatch.chdir(tmp_path)  # yolo without weights: the shipped detector, which is not here
    with pytest.raises(ConfigError, match="weights"):
        gymnasium.make(ENV_ID, perception="yolo")
    with pytest.raises(ConfigError, match="depth_width"):
        gymnasium.make(ENV_ID, config={**SMALL, "depth_width": 320})


def test_yolo_perception_wiring_with_a_tiny_random_detector(tmp_path):
    torch = pytest.importorskip("torch")
    from wtkit.detect import YOLOv5, save_checkpoint

    torch.manual_seed(0)
    model = YOLOv5("n", nc=3, names=["rotor", "blade", "tower"])
    weights = save_checkpoint(tmp_path / "tiny.pt", model, names=["rotor", "blade", "tower"], imgsz=160)
    env = gymnasium.make(
        ENV_ID,
        perception="yolo",
        weights=weights,
        config={**SMALL, "detector_imgsz": 160, "start_tries": 2, "detector_threads": 2},
    )
    detector = env.unwrapped.detector
    seen_threads = []
    predict = detector.predict

    def counting_predict(*args, **kwargs):
        seen_threads.append(torch.get_num_threads())
        return predict(*args, **kwargs)

    detector.predict = counting_predict
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    for _ in range(2):
        obs, r, terminated, truncated, info = env.step(6)
        assert torch.get_num_threads() == 1  # the detector's threads are set for its call only
        assert env.observation_space.contains(obs)
        assert np.isfinite(r)
        if terminated or truncated:
            break
    env.close()
    torch.set_num_threads(threads)
    assert seen_threads and set(seen_threads) == {2}


def _with_missed_frames(env, missed_steps):
    """Make the perception drop the rotor on the given step numbers (1 = first step)."""
    import dataclasses

    inner = env.unwrapped
    perceive = inner._perceive
    calls = {"n": 0}  # patched after the reset: call 1 is the first step

    def flaky(*args):
        calls["n"] += 1
        p = perceive(*args)
        if calls["n"] in missed_steps:
            return dataclasses.replace(p, detected=False, confidence=0.0, box=None, closest_m=None, edge=None)
        return p

    inner._perceive = flaky


@pytest.mark.parametrize(
    ("patience", "missed", "ends_at"),
    [(1, {2}, 2), (3, {2, 3}, None), (3, {2, 3, 5, 6, 7}, 7), (2, {1, 2}, 2)],
)
def test_target_is_lost_after_the_configured_consecutive_misses(patience, missed, ends_at):
    env = _make(lost_after_steps=patience, max_steps=8, success_termination=False)
    env.reset(seed=2)
    _with_missed_frames(env, missed)
    end = None
    for step in range(1, 9):
        obs, r, terminated, truncated, info = env.step(6)  # hover: the rotor stays in view
        assert info["detected"] == (step not in missed)
        if step in missed:
            assert obs[0] == 0.0  # the observation's detected flag
        if terminated:
            end = step
            assert info["lost_target"] and info["reward_terms"]["lost_target"] == -20.0
            assert info["is_success"] is False
            break
        assert not info["lost_target"] and info["reward_terms"]["lost_target"] == 0.0
    assert end == ends_at
    env.close()


def test_lost_after_steps_must_be_positive():
    with pytest.raises(ConfigError, match="lost_after_steps"):
        _make(lost_after_steps=0)


class _TargetAndDistractor:
    """A stand-in detector: the episode turbine's rotor box (from the segmentation mask) and a small
    box of a 'background turbine'; after the reset the distractor scores higher than the target."""

    def __init__(self):
        self.env = None
        self.after_reset = False
        self.distractor = None

    def predict(self, images, channels="rgb"):
        from types import SimpleNamespace

        from wtkit.rl.perception import mask_box

        inner = self.env.unwrapped
        w, h = inner.cfg.width, inner.cfg.height
        _, mask, _, _ = inner._oracle_view(inner.camera(w, h))
        target = mask_box(mask)
        rows, conf = [], []
        if target is not None:
            cx = (target[0] + target[2]) / 2
            x0 = 2.0 if cx > w / 2 else w - 14.0
            self.distractor = (x0, 2.0, x0 + 12.0, 14.0)
            rows += [target, self.distractor]
            conf += [0.15, 0.9] if self.after_reset else [0.8, 0.5]
        return [
            SimpleNamespace(
                xyxy=np.asarray(rows, np.float32).reshape(-1, 4),
                conf=np.asarray(conf, np.float32),
                cls=np.zeros(len(rows), np.int64),
            )
        ]


@pytest.mark.parametrize("track", [True, False])
def test_yolo_perception_tracks_the_episode_turbine_not_the_most_confident_box(track):
    from wtkit.rl.perception import mask_box

    fake = _TargetAndDistractor()
    env = gymnasium.make(
        ENV_ID, perception="yolo", detector=fake, config={**SMALL, "track_target": track, "max_steps": 6}
    )
    fake.env = env
    env.reset(seed=3)
    fake.after_reset = True
    inner = env.unwrapped
    checked = 0
    for action in (2, 2, 4, 3, 6):  # yaw right twice, up, yaw left, hover: the box moves in the image
        obs, r, terminated, truncated, info = env.step(action)
        _, mask, _, _ = inner._oracle_view(inner.camera(inner.cfg.width, inner.cfg.height))
        target = mask_box(mask)
        if target is None or terminated or truncated:
            break
        if track:
            assert info["box"] == pytest.approx(target)
            assert obs[1] == pytest.approx(0.15)  # the target's own (low) confidence
        else:
            assert info["box"] == pytest.approx(fake.distractor)
        checked += 1
    assert checked >= 4
    env.close()


def test_track_conf_above_detector_conf_is_refused():
    with pytest.raises(ConfigError, match="track_conf: 0.3 is above detector_conf 0.25"):
        _make(track_conf=0.3)
