"""Policy zips for tests: stable-baselines3 DQN files of given spaces, and run folders holding one."""

from __future__ import annotations

import json

import gymnasium
import numpy as np

from wtkit.rl.observation import OBS_DIM

SMALL = {"width": 160, "height": 120, "depth_width": 80, "depth_height": 60}
"""A small camera for test environments."""


class Spaces(gymnasium.Env):
    def __init__(self, obs_dim: int = OBS_DIM, n: int = 7) -> None:
        self.observation_space = gymnasium.spaces.Box(-1.0, 1.0, (obs_dim,), dtype=np.float32)
        self.action_space = gymnasium.spaces.Discrete(n)

    def reset(self, *, seed=None, options=None):
        raise NotImplementedError

    def step(self, action):
        raise NotImplementedError


def sb3_zip(path, obs_dim: int = OBS_DIM, n: int = 7, **policy_kwargs):
    """A DQN zip written by stable-baselines3 alone (as train-policy wrote them before wtkit.json)."""
    from stable_baselines3 import DQN

    kwargs = {"net_arch": [128, 128], **policy_kwargs}
    model = DQN("MlpPolicy", Spaces(obs_dim, n), buffer_size=1, policy_kwargs=kwargs, seed=0, device="cpu")
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(str(path))
    return path


def run_folder(tmp_path, name="run"):
    """A folder with a policy zip and the env_config.json of a small environment."""
    folder = tmp_path / name
    folder.mkdir(parents=True)
    (folder / "env_config.json").write_text(json.dumps({"perception": "oracle", "env_config": SMALL}))
    return sb3_zip(folder / "model.zip")
