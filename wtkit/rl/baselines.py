"""Reference policies for the evaluation table: random, a scripted controller, and the
constant-observation wrapper that reproduces what the authors' code fed its DQN.

A policy here is any callable ``obs (OBS_DIM,) float32 -> action int``; it sees exactly the
observation the DQN sees.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import gymnasium
import numpy as np

from wtkit.rl.observation import OBSERVATION_FIELDS

Policy = Callable[[np.ndarray], int]

_IDX = {name: i for i, (name, _) in enumerate(OBSERVATION_FIELDS)}
FORWARD, BACKWARD, YAW_RIGHT, YAW_LEFT, UP, DOWN, HOVER = range(7)
_OPPOSITE = {YAW_RIGHT: YAW_LEFT, YAW_LEFT: YAW_RIGHT, UP: DOWN, DOWN: UP}


class ConstantObservation(gymnasium.ObservationWrapper):
    """Replace every observation by zeros of the same shape (the authors' code returned a constant
    zero image to its DQN; the detector only fed the reward). The reward is untouched."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self._zeros = np.zeros(env.observation_space.shape, dtype=env.observation_space.dtype)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return self._zeros.copy()


class RandomPolicy:
    """Uniformly random actions from its own seeded generator."""

    def __init__(self, seed: int = 0, n_actions: int = 7) -> None:
        self.rng = np.random.default_rng(seed)
        self.n = n_actions

    def __call__(self, obs: np.ndarray) -> int:
        return int(self.rng.integers(self.n))


class ScriptedPolicy:
    """Centre the rotor box, close the distance, then centre the leading edge (authors' action set).

    Decisions use only the observation vector. One yaw step moves the image by
    ``f tan(yaw_step)`` pixels and one vertical step by ``f step_m / D``; the tolerances are half
    of those shifts (0.65 of them), so a correction never overshoots into the opposite one.

    Args:
        width, height: RGB image size (pixels).
        fov_deg: vertical field of view.
        step_m, yaw_step_deg: action sizes.
        max_depth_m: the observation's distance normalisation.
        approach_m: fly forward while the closest rotor depth exceeds this (metres).
    """

    def __init__(
        self,
        width: int = 320,
        height: int = 240,
        fov_deg: float = 73.74,
        step_m: float = 8.0,
        yaw_step_deg: float = 10.0,
        max_depth_m: float = 200.0,
        approach_m: float = 24.0,
    ) -> None:
        self.f = 0.5 * height / math.tan(math.radians(fov_deg) / 2)
        self.w, self.h = width, height
        self.step_m = step_m
        self.yaw_tol = 0.65 * self.f * math.tan(math.radians(yaw_step_deg)) * 2.0 / width
        self.max_depth_m = max_depth_m
        self.approach_m = approach_m
        self._last = HOVER

    def _centre(self, x: float, y: float, distance_m: float) -> int | None:
        y_tol = max(0.05, 0.65 * self.f * self.step_m / max(distance_m, 1.0) * 2.0 / self.h)
        act = None
        if abs(x) > self.yaw_tol:
            act = YAW_RIGHT if x > 0 else YAW_LEFT
        elif abs(y) > y_tol:
            act = UP if y < 0 else DOWN
        # never undo the previous correction at once (clipped boxes jump by more than one step)
        if act is not None and _OPPOSITE.get(act) == self._last:
            return None
        return act

    def __call__(self, obs: np.ndarray) -> int:
        if obs[_IDX["time"]] == 0.0:  # first step of an episode
            self._last = HOVER
        self._last = self._decide(obs)
        return self._last

    def _decide(self, obs: np.ndarray) -> int:
        if obs[_IDX["detected"]] < 0.5:
            return HOVER
        distance = float(obs[_IDX["distance"]]) * self.max_depth_m
        if distance > self.approach_m:
            act = self._centre(float(obs[_IDX["box_cx"]]), float(obs[_IDX["box_cy"]]), distance)
            return FORWARD if act is None else act
        if obs[_IDX["edge_found"]] > 0.5:
            act = self._centre(float(obs[_IDX["edge_mx"]]), float(obs[_IDX["edge_my"]]), distance)
            return HOVER if act is None else act
        return HOVER
