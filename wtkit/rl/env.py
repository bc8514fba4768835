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
from wtkit.rl.config import EnvConfig, load_env_config
from wtkit.rl.drone import Drone, Wind, configure_physics
from wtkit.rl.observation import OBS_DIM, ObsScales, encode_observation
from wtkit.rl.perception import (
    Percept,
    RotorTracker,
    best_rotor_detection,
    blade_regions_from_boxes,
    blade_regions_from_mask,
    detect_frames,
    downsample_depth,
    hub_from_blade_boxes,
    mask_box,
    perceive,
    rotor_blades,
)
from wtkit.rl.reward import StepInputs, in_optimal_region, step_reward

log = logging.getLogger(__name__)

# (forward, left, up, yaw_deg) in units of step_m / yaw_step_deg; body (heading) frame
AUTHORS_ACTIONS: tuple[tuple[str, tuple[float, float, float, float]], ...] = (
    ("forward", (1.0, 0.0, 0.0, 0.0)),
    ("backward", (-1.0, 0.0, 0.0, 0.0)),
    ("yaw_right", (0.0, 0.0, 0.0, -1.0)),
    ("yaw_left", (0.0, 0.0, 0.0, 1.0)),
    ("up", (0.0, 0.0, 1.0, 0.0)),
    ("down", (0.0, 0.0, -1.0, 0.0)),
    ("hover", (0.0, 0.0, 0.0, 0.0)),
)
# (dx, dy, dz) in units of step_m; world frame, heading kept
TRANSLATE_ACTIONS: tuple[tuple[str, tuple[float, float, float]], ...] = (
    ("+x", (1.0, 0.0, 0.0)),
    ("-x", (-1.0, 0.0, 0.0)),
    ("+y", (0.0, 1.0, 0.0)),
    ("-y", (0.0, -1.0, 0.0)),
    ("+z", (0.0, 0.0, 1.0)),
    ("-z", (0.0, 0.0, -1.0)),
    ("hover", (0.0, 0.0, 0.0)),
)
_DISTANCE_QUERY_M = 400.0


def make_detector(weights: str | Path, cfg: EnvConfig) -> Any:
    """The :class:`~wtkit.detect.Detector` of yolo perception with ``cfg``'s input size, confidence
    (the tracker's lower one when ``track_target``), device and compile setting."""
    from wtkit.detect import Detector

    return Detector(
        str(weights),
        imgsz=cfg.detector_imgsz,
        conf=cfg.track_conf if cfg.track_target else cfg.detector_conf,
        device=cfg.detector_device,
        compile=cfg.detector_compile,
    )


def action_names(actions: str) -> list[str]:
    """Names of the 7 discrete actions of an action set ("authors" or "translate")."""
    table = AUTHORS_ACTIONS if actions == "authors" else TRANSLATE_ACTIONS
    return [name for name, _ in table]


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
    :class:`~wtkit.rl.perception.RotorTracker` so that background turbines are ignored,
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
        from wtkit.sim import Simulator, load_scene_config

        self._scene_cfg = load_scene_config(self.cfg.scene_config)
        self._sim = Simulator(self._scene_cfg, self.cfg.width, self.cfg.height)
        d = self.cfg.drone
        self._scales = ObsScales(
            max_depth_m=self.cfg.max_depth_m,
            max_speed_mps=d.max_speed_mps,
            max_climb_mps=d.max_climb_mps,
            max_tilt_rad=math.radians(d.max_tilt_deg),
            max_yaw_rate_rps=math.radians(d.max_yaw_rate_dps),
            max_steps=self.cfg.max_steps,
        )
        self._classes = self._detector_classes() if perception == "yolo" else {}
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

    def _detector_classes(self) -> dict[str, int]:
        """Class indices of ``rotor``, ``blade`` (and ``tower`` when present) in the detector's output."""
        names = [str(n) for n in (getattr(self._detector, "names", None) or ("rotor", "blade", "tower"))]
        missing = [n for n in ("rotor", "blade") if n not in names]
        if missing:
            raise ConfigError(
                f"weights: the detector's classes {names} lack {' and '.join(missing)!s} "
                "(yolo perception needs a rotor and a blade class)"
            )
        return {n: names.index(n) for n in ("rotor", "blade", "tower") if n in names}

    # ----------------------------------------------------------------------------------------
    @property
    def hub_xyz(self) -> np.ndarray:
        """World position of the main turbine's hub (m): the reward's and plots' turbine position."""
        return np.asarray(self._sim.turbines[0].hub_xyz, dtype=np.float64)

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

    def _camera(self, width: int, height: int) -> Any:
        from wtkit.sim import CameraParams

        kin = self.drone.kinematics()
        yaw = kin.rpy[2]
        pos = kin.position
        fwd = (math.cos(yaw), math.sin(yaw), 0.0)
        target = (pos[0] + fwd[0], pos[1] + fwd[1], pos[2])
        return CameraParams(
            position=tuple(pos),
            target=target,
            up=(0.0, 0.0, 1.0),
            fov_deg=self.cfg.fov_deg,
            width=width,
            height=height,
            near=self.cfg.near_m,
            far=self.cfg.far_m,
        )

    def _oracle_view(self, cam: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Depth (planar metres, ground included, inf = sky) and the main rotor's visible masks:
        the whole rotor (hub and blades), the blade index of each pixel (-1: none) and its hub.

        Only the bare pybullet render is needed (no sky, haze, effects or amodal labels).
        """
        from wtkit.sim.background import ground_depth
        from wtkit.sim.camera import linear_depth

        _, _, _, zbuf, seg_raw = self._sim.camera_image(cam, shadow=False)
        h, w = cam.height, cam.width
        seg_raw = np.asarray(seg_raw, dtype=np.int32).reshape(h, w)
        zbuf = np.asarray(zbuf, dtype=np.float32).reshape(h, w)
        depth = ground_depth(cam)
        np.copyto(depth, linear_depth(zbuf, cam.near, cam.far).astype(np.float32), where=seg_raw >= 0)
        blade_ids = np.full((h, w), -1, dtype=np.int8)
        for k, body in enumerate(self._rotor_bodies[1:]):
            blade_ids[seg_raw == body] = k
        hub = seg_raw == self._rotor_bodies[0]
        return depth, (blade_ids >= 0) | hub, blade_ids, hub

    def _capture(self) -> Any:
        """The sensor data of the current pose: the oracle's depth and masks, or the RGB-D frame."""
        cfg = self.cfg
        if self.perception == "oracle":
            return self._oracle_view(self._camera(cfg.depth_width, cfg.depth_height))
        return self._sim.render_view(self._camera(cfg.width, cfg.height), effects=cfg.rgb_effects)

    def _perceive(self, captured: Any = None, detections: Any = None) -> Percept:
        """Percept of the current pose from ``captured`` sensor data (None: capture it now) and, in
        yolo mode, the detector's ``detections`` of its RGB image (None: run the detector now)."""
        cfg = self.cfg
        if captured is None:
            captured = self._capture()
        regions, hub_xy = None, None
        if self.perception == "oracle":
            depth, mask, blades, hub = captured
            sx, sy = cfg.width / cfg.depth_width, cfg.height / cfg.depth_height
            box = mask_box(mask, sx, sy)
            conf = 1.0 if box is not None else 0.0
            if cfg.edge.blade_only:
                regions = blade_regions_from_mask(blades, cfg.width, cfg.height, cfg.edge.region_pad_px)
            if box is not None:
                hub_box = mask_box(hub, sx, sy)
                hub_box = hub_box if hub_box is not None else box
                hub_xy = (0.5 * (hub_box[0] + hub_box[2]), 0.5 * (hub_box[1] + hub_box[3]))
            self._last_rgb = None
        else:
            frame = captured
            det = self._detect(frame.rgb) if detections is None else detections
            xyxy, scores, cls = np.asarray(det.xyxy), np.asarray(det.conf), np.asarray(det.cls)
            if self._tracker is None:
                best = best_rotor_detection(xyxy, scores, cls, self._classes["rotor"])
            else:
                kin = self.drone.kinematics()
                yaw, z = float(kin.rpy[2]), float(kin.position[2])
                dyaw, climb = 0.0, 0.0
                if self._track_pose is not None:
                    dyaw = math.remainder(yaw - self._track_pose[0], math.tau)
                    climb = z - self._track_pose[1]
                self._track_pose = (yaw, z)
                best = self._tracker.update(xyxy, scores, cls, dyaw, climb)
            box, conf = best if best is not None else (None, 0.0)
            if box is not None:
                e = cfg.edge
                mine = rotor_blades(box, xyxy, scores, cls, self._classes["blade"], e.blade_conf, e.blade_overlap)
                hub_xy = hub_from_blade_boxes(xyxy[mine], box)
                if e.blade_only:
                    tower = self._classes.get("tower")
                    towers = (
                        xyxy[(cls.astype(int) == tower) & (scores >= e.blade_conf)]
                        if tower is not None and e.exclude_towers
                        else []
                    )
                    regions = blade_regions_from_boxes(
                        xyxy[mine], np.asarray(towers), cfg.width, cfg.height, e.region_pad_px
                    )
            depth = downsample_depth(frame.depth, cfg.depth_width, cfg.depth_height, cfg.far_m)
            self._last_rgb = frame.rgb
        feathered = regions is not None and self._sim.turbines[0].params.pitch_deg > cfg.edge.feathered_pitch_deg
        percept = perceive(box, conf, depth, cfg.width, cfg.height, cfg.edge, cfg.far_m, regions, hub_xy, feathered)
        if self._tracker is not None:
            self._tracker.set_depth(percept.closest_m)
        return percept

    @property
    def detector(self) -> Any:
        """The detector of yolo perception (None for oracle); several environments may share one."""
        return self._detector

    def _detect(self, rgb: np.ndarray) -> Any:
        """The detector on one RGB image, with ``detector_threads`` torch threads (:func:`detect_frames`)."""
        return detect_frames(self._detector, [rgb], self.cfg.detector_threads)[0]

    def _distance(self) -> float:
        """UAV-turbine distance D: from the drone's centre to the nearest point of the rotor (hub, blades), m."""
        import pybullet as p

        best = math.inf
        for b in self._rotor_bodies:
            for pt in p.getClosestPoints(
                self.drone.body, int(b), distance=_DISTANCE_QUERY_M, physicsClientId=self._sim.client
            ):
                best = min(best, pt[8])
        if not math.isfinite(best):  # farther than the query radius: fall back on the hub
            return float(np.linalg.norm(np.asarray(self.drone.kinematics().position) - self.hub_xyz))
        return float(max(best, 0.0) + self.cfg.drone.radius_m)

    def _start_pose(self, rng: np.random.Generator) -> tuple[tuple[float, float, float], float]:
        cfg = self.cfg
        hub = self.hub_xyz
        axis = np.asarray(self._sim.turbines[0].rotor_axis, dtype=np.float64)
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
        from wtkit.sim import sample_scene

        params = sample_scene(rng, self._scene_cfg, self.cfg.width, self.cfg.height)
        self._sim.build(params)
        self._drone = None  # build() reset the world, the old drone included
        client = self._sim.client
        configure_physics(client, self.cfg.drone)
        turbine = self._sim.turbines[0]
        self._turbine_bodies = tuple(int(b) for t in self._sim.turbines for b in t.body_ids.values())
        self._rotor_bodies = np.asarray(
            [turbine.body_ids[n] for n in ("hub", "blade0", "blade1", "blade2")], dtype=np.int32
        )
        wind = Wind(self.cfg.wind, rng)
        percept = None
        for _ in range(max(1, self.cfg.start_tries)):
            pos, yaw = self._start_pose(rng)
            if self._drone is not None:
                import pybullet as p

                p.removeBody(self._drone.body, physicsClientId=client)
            self._drone = Drone(client, self.cfg.drone, pos, yaw, wind)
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
        cfg = self.cfg
        if cfg.actions == "authors":
            f, left, up, yaw = AUTHORS_ACTIONS[a][1]
            self.drone.move_body(
                f * cfg.step_m, left * cfg.step_m, up * cfg.step_m, yaw * cfg.yaw_step_deg, cfg.min_altitude_m
            )
        else:
            dx, dy, dz = TRANSLATE_ACTIONS[a][1]
            self.drone.move_world(dx * cfg.step_m, dy * cfg.step_m, dz * cfg.step_m, cfg.min_altitude_m)
        return self.drone.fly(cfg.action_duration_s, self._turbine_bodies)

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
            frame = self._sim.render_view(self._camera(self.cfg.width, self.cfg.height), effects=self.cfg.rgb_effects)
            self._last_rgb = frame.rgb
        return self._last_rgb.copy()

    def close(self) -> None:
        if not self._closed:
            self._sim.close()
            self._closed = True
        super().close()
