"""Frozen configuration of the inspection environment, its reward, drone, wind and perception.

A YAML file given as ``config=`` (or ``--config``) is a mapping onto :class:`EnvConfig`; nested
sections (``drone:``, ``wind:``, ``reward:``, ``edge:``) map onto the nested dataclasses (the
drone's and the wind's, :class:`~wtkit.sim.drone.DroneConfig` and :class:`~wtkit.sim.drone.WindConfig`,
are the simulator's, imported here). Unknown keys and out-of-range values raise
:class:`~wtkit.errors.ConfigError` naming the field.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from wtkit.config import check_device, check_range, check_value, from_mapping, load_yaml_mapping
from wtkit.errors import ConfigError
from wtkit.sim.drone import DroneConfig, WindConfig


@dataclass(frozen=True)
class RewardConfig:
    """Constants of the dynamic reward (see :mod:`wtkit.rl.reward`)."""

    region: float = 0.42
    """Half-size of the optimal centring region as a fraction of the image half-size (both axes)."""
    switch_distance_m: float = 30.0
    """Distance at which w1 = w2 = 0.5 (paper Eq. 6)."""
    switch_sharpness: float = 2.0
    """Slope k of tanh(k (D - switch)) in 1/m (paper Eq. 6)."""
    standoff_m: float = 20.0
    """Inspection stand-off distance D* to the hub; the progress term rewards closing |D - D*|."""
    distance_scale: float = 0.4
    """Reward per metre of progress (one 5 m step toward the stand-off earns +2)."""
    line_fill_weight: float = 1.0
    """Weight of the line-fill term of R_insp (line length / longest line of its slope, 0..1)."""
    pose_bonus: float = 40.0
    """Added on a step that ends at the inspection pose (stand-off reached, edge in the optimal region);
    with ``success_termination`` (default) that is the last step, a one-off success bonus."""
    too_close_penalty: float = -4.0
    """Added on every step that ends closer than the stand-off range (safety distance)."""
    step_cost: float = 3.0
    """Subtracted every step: the time/energy an inspection flight spends (0 gives the paper's sum).
    Above the best centring score (+2), so that hovering with the rotor centred costs at least 1 a step."""
    missing_center: float = -2.0
    """Centring score used when the rotor box or the edge line is missing (the minimum of center())."""
    collision_penalty: float = -100.0
    """Reward of a step that ends in a collision (replaces every other term)."""
    lost_target_penalty: float = -20.0
    """Added to the reward of the step on which the rotor stops being detected."""

    def __post_init__(self) -> None:
        check_value("reward.region", self.region, 0.01, 0.99)
        check_value("reward.switch_sharpness", self.switch_sharpness, 0.0)
        check_value("reward.standoff_m", self.standoff_m, 0.0)
        check_value("reward.distance_scale", self.distance_scale, 0.0)
        check_value("reward.step_cost", self.step_cost, 0.0)


@dataclass(frozen=True)
class EdgeConfig:
    """Leading-edge extraction on the depth image: blur, Canny, probabilistic Hough."""

    max_distance_m: float = 45.0
    """Look for the leading edge only when the rotor's closest point is nearer than this (0: always).
    Farther away the edge carries no reward (w2 ~ 0) and its lines are a few noisy pixels."""
    layer_margin_m: float = 4.0
    """The near depth layer: pixels closer than closest + max(layer_margin_m, layer_margin_frac * closest)."""
    layer_margin_frac: float = 0.3
    reject_vertical_deg: float = 0.0
    """Drop lines within this angle of vertical (the authors dropped near-vertical ones; 0 keeps all)."""
    blur_ksize: int = 5
    canny_low: int = 50
    canny_high: int = 150
    hough_threshold: int = 40
    min_line_frac: float = 0.15
    """Minimum line length as a fraction of the image width."""
    max_gap_frac: float = 0.1
    """Maximum gap inside a line as a fraction of the image width."""
    side_probe_px: int = 4
    """Distance either side of a line at which the depth layers are compared."""
    blade_only: bool = True
    """Seek the edge on blade pixels only (oracle: the blades' segmentation mask; yolo: the detector's
    blade boxes inside the tracked rotor's box, minus tower boxes). False: anywhere in the near layer."""
    leading_only: bool = True
    """Keep only leading edges (the blade side that moves first; the rotor turns clockwise seen from
    upwind). False: leading and trailing edges alike."""
    radial_tol_deg: float = 30.0
    """With ``leading_only``: a line more than this angle off the direction from the hub is not a
    blade edge (hub, nacelle, blade tip outlines); 0 switches the test off."""
    jump_m: float = 2.0
    """Blade outlines are depth steps of more than max(jump_m, jump_frac x depth) between neighbours."""
    jump_frac: float = 0.05
    feathered_pitch_deg: float = 45.0
    """Blades pitched beyond this (a parked rotor, known to the inspection crew as the sense of rotation
    is) face their leading edge to an upwind camera: the edge is then each blade's centre line.
    Above 90: never."""
    region_pad_px: int = 3
    """Blade pixels are grown by this much (a blurred silhouette's edge lies just outside the mask)."""
    blade_conf: float = 0.1
    """yolo: confidence a blade box needs to supply blade pixels."""
    exclude_towers: bool = True
    """yolo: remove the detector's tower boxes from the blade pixels."""
    blade_overlap: float = 0.7
    """yolo: share of a blade box's area inside the tracked rotor's box for it to belong to that rotor."""

    def __post_init__(self) -> None:
        if self.blur_ksize < 1 or self.blur_ksize % 2 == 0:
            raise ConfigError(f"edge.blur_ksize: expected an odd integer >= 1, got {self.blur_ksize}")
        check_value("edge.radial_tol_deg", self.radial_tol_deg, 0.0, 90.0)
        check_value("edge.region_pad_px", self.region_pad_px, 0, 64)
        check_value("edge.blade_conf", self.blade_conf, 0.0, 1.0)
        check_value("edge.blade_overlap", self.blade_overlap, 0.0, 1.0)


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines ``wtkit/TurbineInspection-v0`` apart from the perception mode."""

    width: int = 320
    """RGB image width in pixels."""
    height: int = 240
    depth_width: int = 160
    """The depth camera's native (lower) resolution; it is bilinearly upsampled to the RGB size."""
    depth_height: int = 120
    fov_deg: float = 73.74
    """Vertical field of view of both cameras (73.74 deg = 90 deg horizontal at 4:3, AirSim's default)."""
    near_m: float = 0.1
    far_m: float = 1000.0
    max_depth_m: float = 200.0
    """Distances are normalised by (and clipped to) this in the observation."""
    actions: Literal["authors", "translate"] = "authors"
    """authors: forward, backward, yaw right, yaw left, up, down, hover; translate: +x,-x,+y,-y,+z,-z, hover."""
    step_m: float = 8.0
    """Length of one translation action (metres). Authors: 5 m; with 5 m, starts at 150 m need 23 of
    the 30 steps just to close the distance, 8 m leaves room to centre (see docs/env.md)."""
    yaw_step_deg: float = 10.0
    """Angle of one yaw action (degrees)."""
    action_duration_s: float = 2.0
    """Time the controller flies each action before the next observation."""
    max_steps: int = 30
    """Episode length cap (truncation)."""
    start_distance_m: tuple[float, float] = (60.0, 150.0)
    """Start distance from the hub."""
    start_bearing_deg: tuple[float, float] = (-35.0, 35.0)
    """Horizontal angle of the start position off the rotor axis (upwind side)."""
    start_height_offset_m: tuple[float, float] = (-15.0, 15.0)
    """Start altitude relative to the hub height."""
    start_yaw_error_deg: tuple[float, float] = (-12.0, 12.0)
    """Heading error of the start pose relative to looking straight at the hub."""
    start_tries: int = 20
    """Start poses drawn per reset until one shows the rotor (the last one is used regardless)."""
    min_altitude_m: float = 5.0
    """Set-points are clamped above this altitude."""
    standoff_range_m: tuple[float, float] = (12.0, 30.0)
    """Hub distances that count as the inspection stand-off (success requires one)."""
    lost_after_steps: int = 1
    """Consecutive steps without a rotor detection that end the episode (terminated, target lost).
    1: the first missed frame, as in the paper. Larger values tolerate a detector's short drop-outs:
    the observation of a missed step says "not detected" (box fields zero) and the policy may react."""
    success_termination: bool = True
    """End the episode (terminated, success) as soon as the inspection pose is reached. False: fly on
    to the step cap and judge success on the last step (the pose must then be held)."""
    rgb_effects: bool = True
    """Apply the scene's camera effects (noise, blur, exposure) to the RGB image (yolo mode)."""
    detector_imgsz: int = 320
    detector_conf: float = 0.25
    """Confidence a rotor box needs to count as detected; with ``track_target``, the confidence that
    (re)acquires the target at the start of an episode."""
    track_target: bool = True
    """yolo: follow the episode's turbine from frame to frame (:class:`wtkit.rl.tracker.RotorTracker`):
    the rotor box that overlaps the ego-motion prediction of the last one, not the most confident rotor
    box of each frame, which is often a background turbine's. False: the most confident box per frame."""
    track_conf: float = 0.1
    """Confidence enough for a box that continues the track (<= detector_conf)."""
    track_iou: float = 0.1
    """Minimum IoU between the predicted box of the target and a detection that continues its track."""
    detector_device: str = "cpu"
    detector_compile: bool = False
    """Run the detector through ``torch.compile`` (see ``Detector(compile=...)``): faster per step
    once compiled, but the first step of each process waits ~20 s for the compilation."""
    detector_threads: int = 1
    """Torch threads for the detector's forward pass, set for that call only (the rest of the process,
    e.g. the DQN's MLP, keeps its own setting); 0: every CPU core. Why 1: docs/env.md, "Perception
    batched over environments"."""
    scene_config: str | None = None
    """Optional scene YAML (the gen-data SceneConfig); None uses the default scene."""
    drone: DroneConfig = field(default_factory=DroneConfig)
    wind: WindConfig = field(default_factory=WindConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    edge: EdgeConfig = field(default_factory=EdgeConfig)

    def __post_init__(self) -> None:
        for name in ("width", "height", "depth_width", "depth_height"):
            check_value(name, getattr(self, name), 16, 4096)
        if self.depth_width > self.width or self.depth_height > self.height:
            raise ConfigError(
                f"depth_width x depth_height: {self.depth_width}x{self.depth_height} exceeds the RGB size "
                f"{self.width}x{self.height} (the depth camera is the lower-resolution one)"
            )
        check_value("fov_deg", self.fov_deg, 10.0, 150.0)
        check_value("step_m", self.step_m, 0.1)
        check_value("action_duration_s", self.action_duration_s, 0.05)
        check_value("max_steps", self.max_steps, 1)
        check_value("lost_after_steps", self.lost_after_steps, 1)
        check_value("detector_conf", self.detector_conf, 0.0, 1.0)
        check_value("track_conf", self.track_conf, 0.0, 1.0)
        if self.track_conf > self.detector_conf:
            raise ConfigError(
                f"track_conf: {self.track_conf:g} is above detector_conf {self.detector_conf:g} "
                "(continuing a track needs at most the confidence that starts one)"
            )
        check_value("track_iou", self.track_iou, 0.0, 1.0)
        check_device("detector_device", self.detector_device)
        check_range("start_distance_m", self.start_distance_m, 1.0)
        check_range("start_bearing_deg", self.start_bearing_deg, -90.0, 90.0)
        check_range("start_height_offset_m", self.start_height_offset_m)
        check_range("start_yaw_error_deg", self.start_yaw_error_deg, -90.0, 90.0)
        check_range("standoff_range_m", self.standoff_range_m, 0.0)

    def detector_settings(self, weights: str | Path) -> Any:
        """The :class:`~wtkit.detect.settings.DetectorSettings` of yolo perception: ``detector_imgsz``,
        the confidence the detector must report (``track_conf`` when ``track_target``, else
        ``detector_conf``), ``detector_device`` and ``detector_compile``. The environment sets
        ``detector_threads`` around each forward pass itself (the process's thread count stays the
        DQN's)."""
        from wtkit.detect.settings import DetectorSettings

        return DetectorSettings(
            str(weights),
            imgsz=self.detector_imgsz,
            conf=self.track_conf if self.track_target else self.detector_conf,
            device=self.detector_device,
            compile=self.detector_compile,
        )


def load_env_config(source: EnvConfig | Mapping[str, Any] | str | Path | None = None, **overrides: Any) -> EnvConfig:
    """An :class:`EnvConfig` from a config object, a mapping, a YAML path or None (defaults).

    ``overrides`` are applied on top (top-level fields, or nested mappings for sections).
    """
    from wtkit.config import to_mapping

    if source is None:
        base: dict[str, Any] = {}
    elif isinstance(source, EnvConfig):
        base = to_mapping(source)
    elif isinstance(source, Mapping):
        base = dict(source)
    elif isinstance(source, (str, Path)):
        base = load_yaml_mapping(source)
    else:
        raise ConfigError(f"config: expected an EnvConfig, a mapping or a YAML path, got {type(source).__name__}")
    for key, value in overrides.items():
        if isinstance(value, Mapping) and isinstance(base.get(key), Mapping):
            base[key] = {**base[key], **value}
        else:
            base[key] = value
    return from_mapping(EnvConfig, base)
