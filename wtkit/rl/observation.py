"""Encoding of a percept and the drone's own state into the policy's observation vector.

Every element is a float32 in [-1, 1] (see :data:`OBSERVATION_FIELDS` for the meaning of each).
Image coordinates are mapped as ``2 x / W - 1`` (left border -1, right border +1) and
``2 y / H - 1`` (top -1, bottom +1). The drone's state is what its own GPS/IMU knows: the
position relative to the take-off point in the take-off heading frame (x forward, y left, z up),
the altitude, the velocity in the same frame, roll, pitch, and the heading relative to take-off.
Nothing about the turbine's position enters the observation except through the camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wtkit.rl.perception import Percept
from wtkit.sim.drone import Kinematics

OBSERVATION_FIELDS: tuple[tuple[str, str], ...] = (
    ("detected", "1 when a rotor box was detected, else 0"),
    ("confidence", "detector confidence of the box (oracle: 1), 0 when not detected"),
    ("box_x_min", "box left edge, 2 x / W - 1 (0 when not detected)"),
    ("box_y_min", "box top edge, 2 y / H - 1"),
    ("box_x_max", "box right edge, 2 x / W - 1"),
    ("box_y_max", "box bottom edge, 2 y / H - 1"),
    ("box_cx", "box centre x, 2 x / W - 1"),
    ("box_cy", "box centre y, 2 y / H - 1"),
    ("box_w", "box width / W"),
    ("box_h", "box height / H"),
    ("distance", "closest depth in the box / max_depth_m, clipped to [0, 1] (1 when unknown)"),
    ("edge_found", "1 when a leading-edge line was found, else 0"),
    ("edge_x1", "line end 1 x, 2 x / W - 1 (0 when none)"),
    ("edge_y1", "line end 1 y, 2 y / H - 1"),
    ("edge_x2", "line end 2 x, 2 x / W - 1"),
    ("edge_y2", "line end 2 y, 2 y / H - 1"),
    ("edge_mx", "line midpoint x, 2 x / W - 1"),
    ("edge_my", "line midpoint y, 2 y / H - 1"),
    ("edge_fill", "line length / longest line of that slope in the frame, [0, 1]"),
    ("pos_x", "position forward of take-off (take-off heading frame) / 200 m, clipped"),
    ("pos_y", "position left of take-off / 200 m, clipped"),
    ("pos_z", "height above take-off / 200 m, clipped"),
    ("altitude", "altitude above the ground or sea / 200 m, clipped"),
    ("vel_x", "velocity forward (take-off heading frame) / max_speed, clipped"),
    ("vel_y", "velocity left / max_speed, clipped"),
    ("vel_z", "velocity up / max_climb, clipped"),
    ("roll", "roll / max_tilt, clipped"),
    ("pitch", "pitch / max_tilt, clipped"),
    ("yaw_sin", "sin of the heading relative to take-off (left positive)"),
    ("yaw_cos", "cos of the heading relative to take-off"),
    ("yaw_rate", "yaw rate / max_yaw_rate, clipped"),
    ("time", "steps taken / max_steps"),
)
OBS_DIM = len(OBSERVATION_FIELDS)
POSITION_SCALE_M = 200.0


@dataclass(frozen=True)
class ObsScales:
    """Normalisation constants of the observation (from the env config)."""

    max_depth_m: float
    max_speed_mps: float
    max_climb_mps: float
    max_tilt_rad: float
    max_yaw_rate_rps: float
    max_steps: int


def _u(x: float, size: float) -> float:
    return 2.0 * x / size - 1.0


def encode_observation(
    p: Percept,
    kin: Kinematics,
    home_xyz: tuple[float, float, float],
    home_yaw: float,
    step: int,
    s: ObsScales,
) -> np.ndarray:
    """The observation vector (float32, shape ``(OBS_DIM,)``, every element in [-1, 1]).

    Args:
        p: the percept of the current frame.
        kin: the drone's state.
        home_xyz: take-off position (world, metres).
        home_yaw: take-off heading (radians).
        step: steps taken in this episode.
        s: normalisation constants.
    """
    from wtkit.rl.reward import line_fill

    w, h = p.width, p.height
    v = np.zeros(OBS_DIM, dtype=np.float64)
    if p.detected and p.box is not None:
        x0, y0, x1, y1 = p.box
        v[0:10] = (
            1.0,
            p.confidence,
            _u(x0, w),
            _u(y0, h),
            _u(x1, w),
            _u(y1, h),
            _u((x0 + x1) / 2, w),
            _u((y0 + y1) / 2, h),
            (x1 - x0) / w,
            (y1 - y0) / h,
        )
    v[10] = 1.0 if p.closest_m is None else p.closest_m / s.max_depth_m
    if p.edge is not None:
        ex1, ey1, ex2, ey2 = p.edge
        v[11:19] = (
            1.0,
            _u(ex1, w),
            _u(ey1, h),
            _u(ex2, w),
            _u(ey2, h),
            _u((ex1 + ex2) / 2, w),
            _u((ey1 + ey2) / 2, h),
            line_fill(ex1, ey1, ex2, ey2, w, h),
        )
    c, sn = math.cos(home_yaw), math.sin(home_yaw)
    dx, dy, dz = (kin.position[i] - home_xyz[i] for i in range(3))
    vx, vy, vz = kin.velocity
    yaw_rel = kin.rpy[2] - home_yaw
    v[19:32] = (
        (c * dx + sn * dy) / POSITION_SCALE_M,
        (-sn * dx + c * dy) / POSITION_SCALE_M,
        dz / POSITION_SCALE_M,
        kin.position[2] / POSITION_SCALE_M,
        (c * vx + sn * vy) / s.max_speed_mps,
        (-sn * vx + c * vy) / s.max_speed_mps,
        vz / s.max_climb_mps,
        kin.rpy[0] / s.max_tilt_rad,
        kin.rpy[1] / s.max_tilt_rad,
        math.sin(yaw_rel),
        math.cos(yaw_rel),
        kin.yaw_rate / s.max_yaw_rate_rps,
        step / s.max_steps,
    )
    return np.clip(v, -1.0, 1.0).astype(np.float32)
