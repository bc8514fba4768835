"""Reward terms of the dynamic reward against hand-computed values."""

from __future__ import annotations

import math

import pytest

from wtkit.rl.config import RewardConfig
from wtkit.rl.reward import (
    StepInputs,
    axis_score,
    center_score,
    distance_progress,
    dynamic_weights,
    in_optimal_region,
    line_fill,
    max_line_length,
    step_reward,
)

W, H = 320, 240


def test_center_score_hand_values():
    assert center_score(160, 120, W, H) == pytest.approx(2.0)
    assert center_score(0, 0, W, H) == pytest.approx(-2.0)
    assert center_score(320, 240, W, H) == pytest.approx(-2.0)
    assert center_score(0, 120, W, H) == pytest.approx(0.0)  # -1 on x, +1 on y
    # on the border of the optimal region (0.42 of the half-width) the x term is 0
    assert center_score(160 + 0.42 * 160, 120, W, H) == pytest.approx(1.0)
    # half-way from the centre to the region border: +0.5; half-way from there to the image border: -0.5
    assert axis_score(160 + 0.21 * 160, W, 0.42) == pytest.approx(0.5)
    assert axis_score(160 - 0.71 * 160, W, 0.42) == pytest.approx(-0.5)
    # beyond the image border it stays at -1
    assert axis_score(-50, W, 0.42) == pytest.approx(-1.0)
    # a different region on the y axis: 0.5 of the half-height = 60 px
    assert axis_score(120 + 30, H, 0.5) == pytest.approx(0.5)


def test_in_optimal_region():
    assert in_optimal_region(160, 120, W, H)
    assert in_optimal_region(160 + 0.42 * 160, 120, W, H)
    assert not in_optimal_region(160 + 0.43 * 160, 120, W, H)
    assert not in_optimal_region(160, 120 + 0.5 * 120, W, H)


def test_dynamic_weights_hand_values():
    assert dynamic_weights(30.0) == pytest.approx((0.5, 0.5))
    w1, w2 = dynamic_weights(31.0)
    assert w1 == pytest.approx((1 + math.tanh(2.0)) / 2) == pytest.approx(0.9820137900)
    assert w1 + w2 == pytest.approx(1.0)
    assert dynamic_weights(29.0)[0] == pytest.approx(0.0179862100)
    assert dynamic_weights(100.0)[0] == pytest.approx(1.0)
    assert dynamic_weights(5.0)[1] == pytest.approx(1.0)


def test_line_fill_and_longest_line():
    assert max_line_length(1, 0, W, H) == pytest.approx(320)
    assert max_line_length(0, 1, W, H) == pytest.approx(240)
    assert max_line_length(1, 1, W, H) == pytest.approx(240 * math.sqrt(2))
    assert max_line_length(0, 0, W, H) == 0.0
    assert line_fill(0, 120, 320, 120, W, H) == pytest.approx(1.0)
    assert line_fill(80, 50, 240, 50, W, H) == pytest.approx(0.5)
    assert line_fill(0, 0, 120, 120, W, H) == pytest.approx(120 * math.sqrt(2) / (240 * math.sqrt(2)))


def test_distance_progress_toward_standoff():
    assert distance_progress(100.0, 95.0, 20.0, 0.2) == pytest.approx(1.0)
    assert distance_progress(95.0, 100.0, 20.0, 0.2) == pytest.approx(-1.0)
    assert distance_progress(22.0, 18.0, 20.0, 0.2) == pytest.approx(0.0)
    assert distance_progress(20.0, 15.0, 20.0, 0.2) == pytest.approx(-1.0)
    assert distance_progress(20.0, 15.0, 0.0, 0.2) == pytest.approx(1.0)  # the paper's plain -dD


def test_step_reward_blend_at_switch_distance():
    cfg = RewardConfig(step_cost=0.0, distance_scale=0.2)  # the paper's sum, 1 per 5 m
    x = StepInputs(W, H, distance_m=30.0, prev_distance_m=35.0, box=(110, 70, 210, 170), edge=(0, 120, 320, 120))
    r, t = step_reward(x, cfg)
    # progress = 0.2 * (15 - 10) = 1; R_nav = 2 + 1 = 3; R_insp = 2 + 1 + 1 = 4; R = 0.5 * 3 + 0.5 * 4
    assert t["progress"] == pytest.approx(1.0)
    assert t["r_nav"] == pytest.approx(3.0)
    assert t["r_insp"] == pytest.approx(4.0)
    assert r == pytest.approx(3.5)
    assert t["total"] == pytest.approx(r)
    r, t = step_reward(x, RewardConfig(step_cost=1.0, distance_scale=0.2))
    assert r == pytest.approx(2.5) and t["step_cost"] == -1.0
    # at the inspection pose the bonus is added (not weighted)
    at = StepInputs(W, H, 30.0, 35.0, (110, 70, 210, 170), (0, 120, 320, 120), at_pose=True)
    r, t = step_reward(at, RewardConfig(step_cost=1.0, distance_scale=0.2, pose_bonus=2.0))
    assert r == pytest.approx(4.5) and t["pose_bonus"] == 2.0
    near = StepInputs(W, H, 8.0, 8.0, (110, 70, 210, 170), (0, 120, 320, 120), too_close=True)
    cfg = RewardConfig(step_cost=0.0, distance_scale=0.2, standoff_m=20.0, too_close_penalty=-4.0)
    r, t = step_reward(near, cfg)
    # w2 = 1: centre 2 + fill 1 + no progress, then the safety penalty
    assert r == pytest.approx(3.0 - 4.0) and t["too_close"] == -4.0


def test_step_reward_collision_and_lost_target():
    cfg = RewardConfig(step_cost=0.5, distance_scale=0.2)
    box = (110, 70, 210, 170)
    r, t = step_reward(StepInputs(W, H, 25.0, 30.0, box, None, collided=True, at_pose=True), cfg)
    assert r == -100.0 and t["collision"] == -100.0
    # lost target far away: w1 = 1, centre term -2 (missing), no progress, -0.5 step cost, -20 penalty
    r, t = step_reward(StepInputs(W, H, 100.0, 100.0, None, None, lost_target=True), cfg)
    assert r == pytest.approx(-22.5)
    assert t["lost_target"] == -20.0
    # far away with no edge: the inspection part has weight 0, so the reward is centre + progress
    r, _ = step_reward(StepInputs(W, H, 100.0, 105.0, (0, 0, 160, 120), None), cfg)
    assert r == pytest.approx(center_score(80, 60, W, H) + 1.0 - 0.5)


def test_reward_config_validation():
    from wtkit.errors import ConfigError

    with pytest.raises(ConfigError, match="reward.region"):
        RewardConfig(region=1.5)
