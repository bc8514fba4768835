"""Procedural pybullet wind-turbine scene: configuration, sampling, world building and rendering.

Typical use::

    cfg = load_scene_config(None)
    params = sample_scene(np.random.default_rng([seed, index]), cfg, 640, 480)
    with Simulator(cfg, 640, 480) as sim:
        frame = sim.render(params)
"""

from wtkit.sim.camera import CameraParams
from wtkit.sim.config import (
    DEFAULT_SCENE_YAML,
    CameraConfig,
    DistractorConfig,
    EffectsConfig,
    EnvironmentConfig,
    LightConfig,
    SceneConfig,
    SkyConfig,
    TurbineConfig,
    load_scene_config,
)
from wtkit.sim.params import (
    GroundParams,
    HazeParams,
    LightParams,
    SceneParams,
    SkyParams,
    TurbineParams,
    sample_scene,
)
from wtkit.sim.simulator import CLASS_NAMES, Frame, SceneObject, Simulator
from wtkit.sim.world import BladeInfo, TurbineInfo

__all__ = [
    "CLASS_NAMES",
    "DEFAULT_SCENE_YAML",
    "BladeInfo",
    "CameraConfig",
    "CameraParams",
    "DistractorConfig",
    "EffectsConfig",
    "EnvironmentConfig",
    "Frame",
    "GroundParams",
    "HazeParams",
    "LightConfig",
    "LightParams",
    "SceneConfig",
    "SceneObject",
    "SceneParams",
    "Simulator",
    "SkyConfig",
    "SkyParams",
    "TurbineConfig",
    "TurbineInfo",
    "TurbineParams",
    "load_scene_config",
    "sample_scene",
]
