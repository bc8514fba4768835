"""Perception batched over environments: same steps as the unbatched path, lockstep episodes."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

import wtkit.rl  # noqa: F401  (registers the env)
from wtkit.rl import ENV_ID
from wtkit.rl.baselines import ScriptedPolicy
from wtkit.rl.evaluate import run_episodes
from wtkit.rl.vec import BatchedPerceptionVecEnv

SMALL = {"width": 160, "height": 120, "depth_width": 80, "depth_height": 60, "max_steps": 8}
WEIGHTS = "weights/wtkit-yolov5s-turbine.pt"


@pytest.fixture(scope="module")
def detector():
    from wtkit.detect import Detector

    return Detector(WEIGHTS, imgsz=160, conf=0.1, device="cpu")


def _factory(perception, detector=None):
    def make():
        return gymnasium.make(ENV_ID, perception=perception, detector=detector, weights=WEIGHTS, config=SMALL)

    return make


def _roll(venv, actions):
    venv.seed(5)
    out = [venv.reset()]
    for a in actions:
        obs, rew, done, infos = venv.step(np.asarray(a))
        out.append((obs, rew, done, [(i.get("box"), i.get("edge"), i["distance_m"]) for i in infos]))
    venv.close()
    return out


def _assert_same_steps(a, b):
    """Two rollouts of :func:`_roll` are identical: observations, rewards, dones, boxes, edges, distances."""
    np.testing.assert_array_equal(a[0], b[0])
    for (oa, ra, da, ia), (ob, rb, db, ib) in zip(a[1:], b[1:], strict=True):
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(da, db)
        assert ia == ib


ACTIONS = [[0, 2, 4], [0, 0, 3], [4, 5, 6], [0, 1, 0], [2, 0, 0], [0, 0, 0], [3, 4, 0], [0, 0, 5], [0, 6, 0], [1, 0, 2]]


def test_oracle_batched_vec_env_equals_dummy_vec_env_exactly():
    a = _roll(DummyVecEnv([_factory("oracle")] * 3), ACTIONS)
    b = _roll(BatchedPerceptionVecEnv([_factory("oracle")] * 3), ACTIONS)
    _assert_same_steps(a, b)


def test_yolo_batched_vec_env_matches_one_frame_at_a_time(detector):
    """One batched forward per vector step gives the steps of the unbatched path: the detector's
    boxes differ only by floating-point rounding (batch size), far below anything the perception
    thresholds or the observation resolve."""
    a = _roll(DummyVecEnv([_factory("yolo", detector)] * 3), ACTIONS)
    b = _roll(BatchedPerceptionVecEnv([_factory("yolo", detector)] * 3, detector, threads=1), ACTIONS)
    np.testing.assert_allclose(a[0], b[0], atol=1e-5)
    episodes_ended = 0
    for (oa, ra, da, ia), (ob, rb, db, ib) in zip(a[1:], b[1:], strict=True):
        np.testing.assert_allclose(oa, ob, atol=1e-5)
        np.testing.assert_allclose(ra, rb, atol=1e-4)
        np.testing.assert_array_equal(da, db)
        episodes_ended += int(da.sum())
        for (box_a, edge_a, dist_a), (box_b, edge_b, dist_b) in zip(ia, ib, strict=True):
            assert (box_a is None) == (box_b is None) and (edge_a is None) == (edge_b is None)
            if box_a is not None:
                np.testing.assert_allclose(box_a, box_b, atol=1e-3)
            if edge_a is not None:
                assert edge_a == edge_b
            assert dist_a == dist_b
    assert a[1][0].shape == (3, 32)


def test_prepare_step_then_another_action_is_refused():
    env = gymnasium.make(ENV_ID, perception="oracle", config=SMALL)
    env.reset(seed=1)
    env.unwrapped.prepare_step(0)
    with pytest.raises(RuntimeError, match="actions must agree"):
        env.step(2)
    env.close()


def test_grouped_vec_env_equals_one_batched_group():
    import functools

    from wtkit.rl.vec import GroupedVecEnv, inspection_env

    fn = functools.partial(inspection_env, perception="oracle", config=SMALL)
    a = _roll(BatchedPerceptionVecEnv([lambda: fn(None)] * 3), ACTIONS)
    grouped = GroupedVecEnv([fn] * 3, workers=2)
    assert grouped.get_attr("perception") == ["oracle"] * 3
    assert grouped.env_method("seek_episode", 900, 4, indices=[2]) == [None]
    assert grouped.get_attr("next_episode") == [None, None, (900, 4)]
    b = _roll(grouped, ACTIONS)
    _assert_same_steps(a, b)


def test_vec_episodes_are_the_sequential_episodes():
    import functools

    from wtkit.rl.vec import GroupedVecEnv, inspection_env, run_vec_episodes

    cfg = gymnasium.make(ENV_ID, perception="oracle", config=SMALL).unwrapped.cfg

    def scripted():
        return ScriptedPolicy(cfg.width, cfg.height, cfg.fov_deg, cfg.step_m, cfg.yaw_step_deg, cfg.max_depth_m)

    expected = run_episodes(gymnasium.make(ENV_ID, perception="oracle", config=SMALL), scripted(), 5, 0, seed_base=900)
    fn = functools.partial(inspection_env, perception="oracle", config=SMALL)
    for venv in (BatchedPerceptionVecEnv([lambda: fn(None)] * 2), GroupedVecEnv([fn] * 3, workers=2)):
        got: dict[int, tuple[float, int, list]] = {}

        def on_episode(k, infos, ret, got=got):
            assert k not in got
            got[k] = (ret, len(infos) - 1, [i["position"].tolist() for i in infos])

        run_vec_episodes(venv, [scripted() for _ in range(venv.num_envs)], 5, 900, on_episode)
        venv.close()
        assert sorted(got) == list(range(5))
        for k, r in enumerate(expected):  # vector envs keep rewards as float32
            assert got[k][1:] == (r.length, r.trajectory) and got[k][0] == pytest.approx(r.ret, rel=1e-6)


def test_wilson_interval_of_success_rates():
    from wtkit.rl.evaluate import wilson_interval

    lo, hi = wilson_interval(90, 100)
    assert lo == pytest.approx(0.8256, abs=1e-4) and hi == pytest.approx(0.9448, abs=1e-4)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == pytest.approx(1.0)
    assert wilson_interval(0, 0) == (0.0, 1.0)
