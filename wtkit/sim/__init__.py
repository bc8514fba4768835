"""Procedural pybullet wind-turbine scene: configuration, sampling, world building and rendering,
and the sensors and rigid-body drone of the inspection environment (the only package that talks to
pybullet; it is imported on first use).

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
from wtkit.sim.drone import Drone, DroneConfig, Kinematics, Wind, WindConfig
from wtkit.sim.frame import CLASS_NAMES, Frame, SceneObject
from wtkit.sim.params import (
    GroundParams,
    HazeParams,
    LightParams,
    SceneParams,
    SkyParams,
    TurbineParams,
)
from wtkit.sim.sampling import sample_scene
from wtkit.sim.sensors import BodyImage, MainTurbine
from wtkit.sim.simulator import Simulator
from wtkit.sim.world import BladeInfo, TurbineInfo

__all__ = [
    "CLASS_NAMES",
    "DEFAULT_SCENE_YAML",
    "BladeInfo",
    "BodyImage",
    "CameraConfig",
    "CameraParams",
    "DistractorConfig",
    "Drone",
    "DroneConfig",
    "EffectsConfig",
    "EnvironmentConfig",
    "Frame",
    "GroundParams",
    "HazeParams",
    "Kinematics",
    "LightConfig",
    "LightParams",
    "MainTurbine",
    "SceneConfig",
    "SceneObject",
    "SceneParams",
    "Simulator",
    "SkyConfig",
    "SkyParams",
    "TurbineConfig",
    "TurbineInfo",
    "TurbineParams",
    "Wind",
    "WindConfig",
    "load_scene_config",
    "sample_scene",
]
