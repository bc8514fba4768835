"""Episode videos of a policy: the drone's camera with what it perceives, beside a top view of its path.

Each frame shows one observation of an episode (the start, then one per action): on the left the
camera image with the tracked rotor box, the leading-edge line and the optimal centring region;
on the right the x-y plane seen from above with the turbine's rotor, the stand-off band in front
of it, the path flown so far, the start point and the drone's heading; below, a line with the
step, the action that led there, the distance D to the rotor, the step's reward and the return.
The last frame, with the episode's outcome, is held for about a second.

Frames are RGB ``(H, W, 3)`` uint8 arrays; :func:`write_video` writes them as MP4 (OpenCV,
``mp4v``) or GIF (Pillow), atomically.

The frames are drawn by :mod:`wtkit.viz.video_frames` and written by :mod:`wtkit.viz.video_files`;
this module collects an episode's observations (:class:`EpisodeVideo`) and re-exports both.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from wtkit.viz.video_files import DEFAULT_FPS, HOLD_S, VIDEO_FORMATS, check_video_format, hold_frames, write_video
from wtkit.viz.video_frames import (
    OUTCOMES,
    PANEL_PX,
    TurbinePlan,
    VideoStep,
    camera_panel,
    compose_frame,
    frame_size,
    top_view_bounds,
    top_view_panel,
)


def episode_outcome(info: Mapping[str, Any]) -> str:
    """How an episode ended, from the ``info`` of its last step: a key of :data:`OUTCOMES`."""
    if info.get("is_success", False):
        return "success"
    if info.get("collided", False):
        return "collision"
    if info.get("lost_target", False):
        return "lost"
    return "step cap"


@dataclass
class EpisodeVideo:
    """The observations of one episode, composed into frames at the end (the top view's extent is the whole path's)."""

    turbine: TurbinePlan
    max_steps: int
    region: float | None = None
    """Half-size of the optimal centring region as a fraction of the image half-size (None: not drawn)."""
    panel_px: int = PANEL_PX
    steps: list[VideoStep] = field(default_factory=list)

    def add(self, rgb: np.ndarray, info: Mapping[str, Any], action: str | None = None, reward: float = 0.0) -> None:
        """Append an observation: the camera image and the env's ``info`` of that step (or of the reset)."""
        ret = (self.steps[-1].ret if self.steps else 0.0) + float(reward)
        pos = np.asarray(info["position"], dtype=np.float64)
        self.steps.append(
            VideoStep(
                rgb=np.asarray(rgb, dtype=np.uint8),
                step=int(info.get("step", len(self.steps))),
                position=(float(pos[0]), float(pos[1]), float(pos[2])),
                yaw=float(info["yaw"]),
                distance_m=float(info["distance_m"]),
                box=None if info.get("box") is None else tuple(float(v) for v in info["box"]),
                edge=None if info.get("edge") is None else tuple(float(v) for v in info["edge"]),
                at_pose=bool(info.get("at_inspection_pose", False)),
                action=action,
                reward=float(reward),
                ret=ret,
            )
        )

    def frames(self, outcome: str | None = None) -> list[np.ndarray]:
        """One composed RGB frame per observation; ``outcome`` (a key of :data:`OUTCOMES`) is drawn on the last."""
        if not self.steps:
            raise ValueError("EpisodeVideo.frames: no observation added")
        bounds = top_view_bounds([s.position[:2] for s in self.steps], self.turbine)
        path = [s.position[:2] for s in self.steps]
        last = len(self.steps) - 1
        return [
            compose_frame(
                s,
                path[: k + 1],
                self.turbine,
                bounds,
                self.max_steps,
                region=self.region,
                outcome=outcome if k == last else None,
                panel_px=self.panel_px,
            )
            for k, s in enumerate(self.steps)
        ]


__all__ = [
    "DEFAULT_FPS",
    "HOLD_S",
    "OUTCOMES",
    "PANEL_PX",
    "VIDEO_FORMATS",
    "EpisodeVideo",
    "TurbinePlan",
    "VideoStep",
    "camera_panel",
    "check_video_format",
    "compose_frame",
    "episode_outcome",
    "frame_size",
    "hold_frames",
    "top_view_bounds",
    "top_view_panel",
    "write_video",
]
