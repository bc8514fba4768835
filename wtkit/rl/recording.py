"""Training-time recording wrapper: trajectories of every N-th episode (for the paper's Fig. 7)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np


class TrajectoryRecorder(gymnasium.Wrapper):
    """Append the flown path of every ``every``-th episode to a JSON-lines file.

    Each line: ``episode`` (0-based index of this env's episodes), ``positions`` ((T + 1, 3)
    world metres), ``hub``, ``base`` (tower base), ``rotor_axis``, ``rotor_radius_m``,
    ``return``, ``length``, ``success``. The file is appended and flushed per episode, so a
    killed run keeps what it recorded.
    """

    def __init__(self, env: gymnasium.Env, path: str | Path, every: int = 100) -> None:
        super().__init__(env)
        self.path = Path(path)
        self.every = max(1, int(every))
        self._episode = -1
        self._positions: list[list[float]] = []
        self._ret = 0.0

    @property
    def episode(self) -> int:
        """Index of the episode in progress (the ``episode`` of its line; -1 before the first reset)."""
        return self._episode

    def seek_episode(self, index: int) -> None:
        """Number the episode that the next ``reset`` starts ``index`` (the next ones ``index + 1``, ...).

        Which episodes are recorded follows the new numbering (every ``every``-th from 0).

        Raises:
            ValueError: ``index`` is negative.
        """
        if int(index) < 0:
            raise ValueError(f"seek_episode: index must be >= 0, got {index!r}")
        self._episode = int(index) - 1

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        obs, info = self.env.reset(**kwargs)
        self._episode += 1
        self._positions = [np.asarray(info["position"]).round(3).tolist()]
        self._ret = 0.0
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._positions.append(np.asarray(info["position"]).round(3).tolist())
        self._ret += float(reward)
        if (terminated or truncated) and self._episode % self.every == 0:
            turbine = self.env.unwrapped.main_turbine
            line = {
                "episode": self._episode,
                "positions": self._positions,
                "hub": np.asarray(turbine.hub_xyz, dtype=float).round(3).tolist(),
                "base": np.asarray(turbine.base_xyz, dtype=float).round(3).tolist(),
                "rotor_axis": np.asarray(turbine.rotor_axis, dtype=float).round(5).tolist(),
                "rotor_radius_m": float(turbine.rotor_radius_m),
                "return": round(self._ret, 4),
                "length": len(self._positions) - 1,
                "success": bool(info.get("is_success", False)),
            }
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with self.path.open("a", encoding="utf-8") as fh:
                fh.write(json.dumps(line) + "\n")
        return obs, reward, terminated, truncated, info
