"""``wtkit/TurbineInspection-v0``: fly a position-hold drone to the inspection stand-off of a wind turbine."""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any, Literal

import gymnasium
import numpy as np
from gymnasium import spaces

from wtkit.errors import ConfigError
from wtkit.rl.actions import AUTHORS_ACTIONS, TRANSLATE_ACTIONS, action_names, move_setpoint
from wtkit.rl.config import EnvConfig, load_env_config
from wtkit.rl.observation import OBS_DIM, ObsScales, encode_observation
from wtkit.rl.perception import Percept, detect_frames
from wtkit.rl.reward import StepInputs, in_optimal_region, step_reward
from wtkit.rl.sensing import (
    OracleView,
    detection_percept,
    detector_classes,
    drone_camera,
    make_detector,
    oracle_percept,
    oracle_view,
)
from wtkit.rl.tracker import Box, RotorTracker, best_rotor_detection
from wtkit.sim import CameraParams, MainTurbine, Simulator, load_scene_config, sample_scene
from wtkit.sim.drone import Drone, Wind

log = logging.getLogger(__name__)

_DISTANCE_QUERY_M = 400.0  # the rotor's closest point is searched up to here; farther, D is the hub distance

__all__ = ["AUTHORS_ACTIONS", "TRANSLATE_ACTIONS", "TurbineInspectionEnv", "action_names", "make_detector"]


class TurbineInspectionEnv(gymnasium.Env):
    """Approach a wind turbine and frame a blade's leading edge, seeing it through a detector.

    ## Description
    The paper's task (Dynamic Reward in DQN for Autonomous Navigation of UAVs using Object
    Detection, section III): a GPS position-hold drone starts 60-150 m from a randomised turbine
    (the gen-data scene: turbine type and size, rotor azimuth, sky, sea or land, lighting, all
    seeded per episode) with the rotor in view, and must reach the inspection stand-off in front
    of the rotor with a blade's leading edge in the optimal region of the image. The world is
    pybullet (DIRECT); the drone is a rigid body with mass and a collision sphere flown by a
    position set-point controller at 240 Hz physics with speed and tilt limits, in a mean wind
    plus gusts. A forward camera on a levelled gimbal (aligned with the heading) gives RGB and a
    lower-resolution depth image.

    ## Action Space
    ``Discrete(7)``. ``actions="authors"`` (default): 0 forward, 1 backward, 2 yaw right, 3 yaw
    left, 4 up, 5 down, 6 hover; translations move the set-point by ``step_m`` (8 m; the
    authors used 5 m) along the heading or vertically, yaws turn it by ``yaw_step_deg`` (10
    degrees). ``actions="translate"`` (the AirSim example's set): 0 +x, 1 -x, 2 +y, 3 -y, 4 +z,
    5 -z, 6 hover in the world frame. Each action is flown by the controller for
    ``action_duration_s`` (2 s) before the next observation.

    ## Observation Space
    ``Box(-1, 1, (32,), float32)``: the detector's box of the episode's rotor (flag, confidence,
    corners, centre, size; followed from frame to frame by
    :class:`~wtkit.rl.tracker.RotorTracker` so that background turbines are ignored,
    ``track_target``), the closest depth in the box, the leading-edge line (flag, end points,
    midpoint, fill), the drone's own GPS/IMU state relative to take-off (position, altitude,
    velocity, roll, pitch, heading, yaw rate) and the elapsed fraction of the episode.
    :data:`wtkit.rl.observation.OBSERVATION_FIELDS` documents every element. With
    ``perception="yolo"`` nothing from the simulator enters it beyond the camera images and the
    drone's own state; ``perception="oracle"`` takes the box from the rotor's segmentation mask
    (confidence 1) and is otherwise identical.

    ## Rewards
    The dynamic reward ``R = w1 R_nav + w2 R_insp`` of :mod:`wtkit.rl.reward`, with D the
    distance from the drone to the nearest point of the rotor: centring of the rotor box far
    away, centring and length of the leading-edge line near the turbine (w1 = w2 at 30 m), 0.4
    per metre of progress toward the 20 m stand-off, +40 on reaching the inspection pose, -4 per
    step closer than the stand-off range, -3 per step; -100 for a collision, -20 when the target
    is lost. ``info["reward_terms"]`` holds every term.

    ## Starting State
    Hub distance uniform in ``start_distance_m`` (60-150 m), bearing off the rotor axis in
    ``start_bearing_deg`` (+-35 deg, upwind side), altitude hub height + ``start_height_offset_m``
    (+-15 m), heading toward the hub + ``start_yaw_error_deg`` (+-12 deg); poses whose first
    frame does not show the rotor, or that start within 30 m of it, are redrawn.

    ## Episode End
    ``terminated`` on a collision with the turbine, when the rotor is no longer detected
    (``lost_after_steps`` consecutive steps without a detection, default 1), or
    (``success_termination``, default) when the inspection pose is reached; ``truncated``
    after ``max_steps`` (30) steps. The inspection pose: D inside ``standoff_range_m``
    (12-30 m), rotor detected and the leading-edge midpoint inside the optimal region;
    ``info["is_success"]`` (on the last step) says whether the episode ended there without a
    collision or loss of the target.

    ## Arguments
    ``gymnasium.make("wtkit/TurbineInspection-v0", perception="yolo" | "oracle", weights=None,
    config=None, render_mode=None)``: ``perception="yolo"`` (default) runs the detector in the
    loop, ``weights`` its checkpoint (None: the shipped ``weights/wtkit-yolov5s-turbine.pt``, from
    the current folder; its classes must include ``rotor`` and ``blade``); ``perception="oracle"``
    is the ablation that reads the rotor's segmentation mask (no detector, ``weights`` unused).
    ``config`` is an :class:`~wtkit.rl.config.EnvConfig`, a mapping or a YAML path. Seeds:
    ``reset(seed=s)`` starts the episode stream ``s``; episode k of stream s uses
    ``numpy.random.default_rng([s, k])`` for the scene, start pose and wind.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(
        self,
        perception: Literal["oracle", "yolo"] = "yolo",
        weights: str | Path | None = None,
        config: EnvConfig | dict[str, Any] | str | Path | None = None,
        render_mode: str | None = None,
        detector: Any = None,
    ) -> None:
        if perception not in ("oracle", "yolo"):
            raise ConfigError(f"perception: expected 'oracle' or 'yolo', got {perception!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.cfg = load_env_config(config)
        self.perception = perception
        self.render_mode = render_mode
        self.action_space = spaces.Discrete(7)
        self.observation_space = spaces.Box(-1.0, 1.0, (OBS_DIM,), dtype=np.float32)
        self._detector = detector
        if perception == "yolo" and detector is None:
            from wtkit.rl.weights import detector_weights

            self._detector = make_detector(detector_weights(weights, "weights=PATH"), self.cfg)
        self._scene_cfg = load_scene_config(self.cfg.scene_config)
        self._world = Simulator(self._scene_cfg, self.cfg.width, self.cfg.height)
        d = self.cfg.drone
        self._scales = ObsScales(
            max_depth_m=self.cfg.max_depth_m,
            max_speed_mps=d.max_speed_mps,
            max_climb_mps=d.max_climb_mps,
            max_tilt_rad=math.radians(d.max_tilt_deg),
            max_yaw_rate_rps=math.radians(d.max_yaw_rate_dps),
            max_steps=self.cfg.max_steps,
        )
        self._classes = detector_classes(self._detector) if perception == "yolo" else {}
        self._tracker: RotorTracker | None = None
        if perception == "yolo" and self.cfg.track_target:
            focal_px = 0.5 * self.cfg.height / math.tan(math.radians(self.cfg.fov_deg) / 2.0)
            self._tracker = RotorTracker(
                self.cfg.detector_conf, self.cfg.track_conf, self.cfg.track_iou, focal_px, self._classes["rotor"]
            )
        self._pending: dict[str, Any] | None = None
        self._track_pose: tuple[float, float] | None = None
        self._seed_base: int | None = None
        self._episode = 0
        self._drone: Drone | None = None
        self._last_rgb: np.ndarray | None = None
        self._closed = False

    # ----------------------------------------------------------------------------------------
    @property
    def simulator(self) -> Simulator:
        """The episode's world (rebuilt by every ``reset``): read it (e.g. for the edge truth,
        :mod:`wtkit.rl.edge_truth`), do not build it."""
        return self._world

    @property
    def main_turbine(self) -> MainTurbine:
        """The episode's turbine (after ``reset``): hub, base, rotor axis and radius, pitch, body ids."""
        return self._world.main_turbine

    @property
    def hub_xyz(self) -> np.ndarray:
        """World position of the main turbine's hub (m): the reward's and plots' turbine position (read-only)."""
        return self.main_turbine.hub_xyz

    @property
    def next_episode(self) -> tuple[int, int] | None:
        """``(stream, index)`` of the episode that the next ``reset()`` without a seed starts.

        None until the stream is chosen (by ``reset(seed=s)``, :meth:`seek_episode` or a first
        unseeded reset). ``info["episode_seed"]`` names the episode in progress.
        """
        return None if self._seed_base is None else (self._seed_base, self._episode)

    def seek_episode(self, stream: int, index: int) -> None:
        """Make the next ``reset()`` without a seed start episode ``index`` of stream ``stream``.

        The episode is the one ``reset(seed=stream)`` followed by ``index`` further resets would
        start (scene, start pose and wind from ``numpy.random.default_rng([stream, index])``); the
        resets after it go on with ``index + 1``, ``index + 2``, ... A ``reset(seed=s)`` still
        starts stream ``s`` at 0.

        Raises:
            ValueError: ``stream`` or ``index`` is negative.
        """
        if int(stream) < 0 or int(index) < 0:
            raise ValueError(f"seek_episode: stream and index must be >= 0, got {stream!r}, {index!r}")
        self._seed_base, self._episode = int(stream), int(index)

    @property
    def drone(self) -> Drone:
        """The drone of the current episode (after ``reset``)."""
        if self._drone is None:
            raise RuntimeError("call reset() first")
        return self._drone

    def camera(self, width: int | None = None, height: int | None = None) -> CameraParams:
        """The drone's forward camera now (after ``reset``), ``width`` x ``height`` pixels (default: the
        RGB image's, ``cfg.width`` x ``cfg.height``, the image ``info["box"]`` and ``info["edge"]`` are in)."""
        cfg = self.cfg
        return drone_camera(self.drone.kinematics(), cfg, width or cfg.width, height or cfg.height)

    def _oracle_view(self, cam: CameraParams) -> OracleView:
        """Depth (planar metres, ground included, inf = sky) and the main rotor's visible masks of ``cam``
        (:func:`wtkit.rl.sensing.oracle_view`)."""
        return oracle_view(self._world, cam)

    def _capture(self) -> Any:
        """The sensor data of the current pose: the oracle's depth and masks, or the RGB-D frame."""
        cfg = self.cfg
        if self.perception == "oracle":
            return self._oracle_view(self.camera(cfg.depth_width, cfg.depth_height))
        return self._world.render_view(self.camera(cfg.width, cfg.height), effects=cfg.rgb_effects)

    def _perceive(self, captured: Any = None, detections: Any = None) -> Percept:
        """Percept of the current pose from ``captured`` sensor data (None: capture it now) and, in
        yolo mode, the detector's ``detections`` of its RGB image (None: run the detector now)."""
        cfg = self.cfg
        if captured is None:
            captured = self._capture()
        feathered = self.main_turbine.pitch_deg > cfg.edge.feathered_pitch_deg
        if self.perception == "oracle":
            percept = oracle_percept(captured, cfg, feathered)
            self._last_rgb = None
        else:
            frame = captured
            det = self._detect(frame.rgb) if detections is None else detections
            xyxy, scores, cls = np.asarray(det.xyxy), np.asarray(det.conf), np.asarray(det.cls)
            target = self._target(xyxy, scores, cls)
            percept = detection_percept(xyxy, scores, cls, target, frame.depth, cfg, self._classes, feathered)
            self._last_rgb = frame.rgb
        if self._tracker is not None:
            self._tracker.set_depth(percept.closest_m)
        return percept

    def _target(self, xyxy: np.ndarray, scores: np.ndarray, cls: np.ndarray) -> tuple[Box, float] | None:
        """The episode rotor's box and confidence among one frame's detections (None: not detected):
        followed by the tracker from the drone's ego-motion since the last frame, or the most confident."""
        if self._tracker is None:
            return best_rotor_detection(xyxy, scores, cls, self._classes["rotor"])
        kin = self.drone.kinematics()
        yaw, z = float(kin.rpy[2]), float(kin.position[2])
        dyaw, climb = 0.0, 0.0
        if self._track_pose is not None:
            dyaw = math.remainder(yaw - self._track_pose[0], math.tau)
            climb = z - self._track_pose[1]
        self._track_pose = (yaw, z)
        return self._tracker.update(xyxy, scores, cls, dyaw, climb)

    @property
    def detector(self) -> Any:
        """The detector of yolo perception (None for oracle); several environments may share one."""
        return self._detector

    def _detect(self, rgb: np.ndarray) -> Any:
        """The detector on one RGB image, with ``detector_threads`` torch threads (:func:`detect_frames`)."""
        return detect_frames(self._detector, [rgb], self.cfg.detector_threads)[0]

    def _distance(self) -> float:
        """UAV-turbine distance D: from the drone's centre to the nearest point of the rotor (hub, blades), m."""
        rotor = self.main_turbine.rotor_body_ids
        best = self._world.closest_distance(self.drone.body, rotor, _DISTANCE_QUERY_M)
        if not math.isfinite(best):  # farther than the query radius: fall back on the hub
            return float(np.linalg.norm(np.asarray(self.drone.kinematics().position) - self.hub_xyz))
        return float(max(best, 0.0) + self.cfg.drone.radius_m)

    def _start_pose(self, rng: np.random.Generator) -> tuple[tuple[float, float, float], float]:
        cfg = self.cfg
        hub = self.hub_xyz
        axis = np.asarray(self.main_turbine.rotor_axis, dtype=np.float64)
        heading = math.atan2(axis[1], axis[0])
        bearing = heading + math.radians(rng.uniform(*cfg.start_bearing_deg))
        dist = rng.uniform(*cfg.start_distance_m)
        dz = rng.uniform(*cfg.start_height_offset_m)
        z = max(hub[2] + dz, cfg.min_altitude_m + 1.0)
        dz = z - hub[2]
        horiz = math.sqrt(max(dist * dist - dz * dz, 1.0))
        pos = (hub[0] + horiz * math.cos(bearing), hub[1] + horiz * math.sin(bearing), z)
        yaw = math.atan2(hub[1] - pos[1], hub[0] - pos[0]) + math.radians(rng.uniform(*cfg.start_yaw_error_deg))
        return pos, yaw

    # ----------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if seed is not None:
            self._seed_base, self._episode = int(seed), 0
        elif self._seed_base is None:
            self._seed_base = int(self.np_random.integers(2**31))
        episode = self._episode
        self._episode += 1
        self._pending = None
        rng = np.random.default_rng([self._seed_base, episode])
        params = sample_scene(rng, self._scene_cfg, self.cfg.width, self.cfg.height)
        world = self._world
        world.build(params)
        self._drone = None  # build() reset the world, the old drone included
        world.configure_physics(self.cfg.drone)
        self._turbine_bodies = world.turbine_body_ids
        wind = Wind(self.cfg.wind, rng)
        percept = None
        for _ in range(max(1, self.cfg.start_tries)):
            pos, yaw = self._start_pose(rng)
            if self._drone is not None:
                world.remove_body(self._drone.body)
            self._drone = world.add_drone(self.cfg.drone, pos, yaw, wind)
            if self._tracker is not None:
                self._tracker.reset()
                self._track_pose = None
            percept = self._perceive()
            if percept.detected and self._distance() > self.cfg.reward.switch_distance_m:
                break
        assert percept is not None
        self._home = pos
        self._home_yaw = yaw
        self._step = 0
        self._missed = 0 if percept.detected else 1
        self._percept = percept
        self._distance_m = self._distance()
        self._seed_info = (self._seed_base, episode)
        obs = encode_observation(percept, self.drone.kinematics(), self._home, self._home_yaw, 0, self._scales)
        lost = self._missed >= self.cfg.lost_after_steps
        return obs, self._info(percept, {}, collided=False, lost=lost, success=False, end=False)

    def _at_inspection_pose(self, p: Percept, distance_m: float) -> bool:
        lo, hi = self.cfg.standoff_range_m
        if not (p.detected and p.edge is not None and lo <= distance_m <= hi):
            return False
        mx, my = (p.edge[0] + p.edge[2]) / 2.0, (p.edge[1] + p.edge[3]) / 2.0
        return in_optimal_region(mx, my, p.width, p.height, self.cfg.reward.region)

    def _check_action(self, action: Any) -> int:
        if self._drone is None:
            raise RuntimeError("call reset() before step()")
        a = int(action)
        if not 0 <= a < 7:
            raise ValueError(f"action {action!r} outside Discrete(7)")
        return a

    def _fly(self, a: int) -> bool:
        """Move the set-point by action ``a`` and fly it for one action period; True on a collision."""
        move_setpoint(self.drone, self.cfg, a)
        return self.drone.fly(self.cfg.action_duration_s, self._turbine_bodies)

    def prepare_step(self, action: Any) -> np.ndarray | None:
        """The first half of ``step(action)``, for a detector batched over environments.

        Flies ``action`` and captures the camera frame; returns the RGB image the detector has to
        see (yolo perception) or None (oracle). Hand its detections to :meth:`provide_detections`;
        the next ``step(action)`` with the same action (through any wrappers) then finishes the
        step with them instead of flying and running the detector itself. The result is that of a
        plain ``step(action)`` (:class:`wtkit.rl.vec.BatchedPerceptionVecEnv` relies on this).
        """
        a = self._check_action(action)
        collided = self._fly(a)
        captured = self._capture()
        self._pending = {"action": a, "collided": collided, "captured": captured, "detections": None}
        return None if self.perception == "oracle" else captured.rgb

    def provide_detections(self, detections: Any) -> None:
        """The detector's output for the image :meth:`prepare_step` returned."""
        if self._pending is None:
            raise RuntimeError("provide_detections() without a prepare_step()")
        self._pending["detections"] = detections

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        a = self._check_action(action)
        cfg = self.cfg
        pending, self._pending = self._pending, None
        if pending is not None:
            if pending["action"] != a:
                raise RuntimeError(f"step({a}) after prepare_step({pending['action']}): the actions must agree")
            collided, captured, detections = pending["collided"], pending["captured"], pending["detections"]
        else:
            collided, captured, detections = self._fly(a), None, None
        self._step += 1
        percept = self._perceive(captured, detections)
        prev = self._distance_m
        self._distance_m = self._distance()
        self._missed = 0 if percept.detected else self._missed + 1
        lost = self._missed >= cfg.lost_after_steps
        at_pose = self._at_inspection_pose(percept, self._distance_m)
        reward, terms = step_reward(
            StepInputs(
                width=cfg.width,
                height=cfg.height,
                distance_m=self._distance_m,
                prev_distance_m=prev,
                box=percept.box,
                edge=percept.edge,
                collided=collided,
                lost_target=lost,
                at_pose=at_pose,
                too_close=self._distance_m < cfg.standoff_range_m[0],
            ),
            cfg.reward,
        )
        terminated = bool(collided or lost or (cfg.success_termination and at_pose))
        truncated = bool(self._step >= cfg.max_steps and not terminated)
        end = terminated or truncated
        success = bool(end and at_pose and not collided and not lost)
        self._percept = percept
        obs = encode_observation(percept, self.drone.kinematics(), self._home, self._home_yaw, self._step, self._scales)
        info = self._info(percept, terms, collided=collided, lost=lost, success=success, end=end)
        return obs, reward, terminated, truncated, info

    def _info(self, p: Percept, terms: dict, *, collided: bool, lost: bool, success: bool, end: bool) -> dict:
        kin = self.drone.kinematics()
        info: dict[str, Any] = {
            "reward_terms": dict(terms),
            "distance_m": self._distance_m,
            "distance_error_m": abs(self._distance_m - self.cfg.reward.standoff_m),
            "position": np.asarray(kin.position, dtype=np.float64),
            "yaw": float(kin.rpy[2]),
            "hub": self.hub_xyz.copy(),
            "box": None if p.box is None else tuple(p.box),
            "edge": None if p.edge is None else tuple(p.edge),
            "collided": bool(collided),
            "lost_target": bool(lost),
            "detected": bool(p.detected),
            "at_inspection_pose": self._at_inspection_pose(p, self._distance_m),
            "episode_seed": self._seed_info,
            "step": self._step,
        }
        if end:
            info["is_success"] = bool(success)
        return info

    def render(self) -> np.ndarray | None:
        """The RGB image of the current view, (H, W, 3) uint8 (``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array" or self._drone is None:
            return None
        if self._last_rgb is None:
            frame = self._world.render_view(self.camera(), effects=self.cfg.rgb_effects)
            self._last_rgb = frame.rgb
        return self._last_rgb.copy()

    def close(self) -> None:
        if not self._closed:
            self._world.close()
            self._closed = True
        super().close()
