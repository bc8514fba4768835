"""The dynamic reward of the paper (section III-D), as pure functions.

All positions are image pixels with the origin at the top-left corner, x to the right and y down.
Distances are metres. Every constant lives in :class:`wtkit.rl.config.RewardConfig`.

The reward of one step is

    R = w1(D) * R_nav + w2(D) * R_insp                     (paper Eq. 3)
    R_nav  = center(rotor box centre) + progress          (Eq. 4)
    R_insp = center(edge midpoint) + progress + line_fill (Eq. 5 plus the line term of the text)
    w1 = (1 + tanh(k (D - D_switch))) / 2, w2 = 1 - w1    (Eqs. 6-7, k = 2 /m, D_switch = 30 m)

with ``progress = -scale * dD``, the paper's ``-dD`` expressed per metre (``scale`` = 0.4 /m, so
one 5 m step straight at the turbine earns +2). wtkit measures ``dD`` as the change of the
distance error ``|D - D_standoff|``: far from the turbine this is exactly the change of the
UAV-turbine distance, and inside the stand-off it stops paying for flying into the rotor.
Two terms beyond the paper make the reward say what success is: ``pose_bonus`` on every step
that ends at the inspection pose (the stand-off distance with the leading edge in the optimal
region), without which hovering far away with the rotor centred pays as much as inspecting,
``too_close_penalty`` on every step that ends inside the stand-off's minimum distance, and
a constant ``step_cost`` (the time and energy a step spends, the paper's proposed
extension) is subtracted every step. A collision replaces the whole reward by
``collision_penalty``; losing the target adds ``lost_target_penalty`` to that (last) step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wtkit.rl.config import RewardConfig


def axis_score(p: float, size: float, region: float) -> float:
    """Piecewise-linear centring score along one image axis.

    Args:
        p: coordinate in pixels (0 .. size).
        size: image size along this axis in pixels.
        region: half-size of the optimal region as a fraction of the half-size of the image (0, 1).

    Returns:
        +1 at the image centre, 0 on the border of the optimal region, -1 on (and beyond) the
        image border; linear in between.
    """
    half = size / 2.0
    u = abs(p - half) / half
    if u <= region:
        return 1.0 - u / region
    return max(-1.0, -(u - region) / (1.0 - region))


def center_score(px: float, py: float, width: int, height: int, region: float = 0.42) -> float:
    """The paper's centring function (Fig. 4): x and y axis scores summed, in [-2, 2].

    Args:
        px, py: the point (box centre or edge midpoint) in pixels.
        width, height: image size in pixels.
        region: optimal-region half-size as a fraction of the image half-size, the same on
            both axes (the authors used 400 px of a 1920 px frame: 0.42).
    """
    return axis_score(px, width, region) + axis_score(py, height, region)


def in_optimal_region(px: float, py: float, width: int, height: int, region: float = 0.42) -> bool:
    """True when the point lies inside the optimal region on both axes (both axis scores >= 0)."""
    return axis_score(px, width, region) >= 0.0 and axis_score(py, height, region) >= 0.0


def dynamic_weights(d: float, switch_m: float = 30.0, sharpness: float = 2.0) -> tuple[float, float]:
    """Weights (w1, w2) of the navigation and inspection rewards at UAV-turbine distance ``d`` metres.

    w1 = (1 + tanh(sharpness * (d - switch_m))) / 2 and w2 = 1 - w1 (paper Eqs. 6-7).
    """
    w1 = 0.5 * (1.0 + math.tanh(sharpness * (d - switch_m)))
    return w1, 1.0 - w1


def max_line_length(dx: float, dy: float, width: int, height: int) -> float:
    """Longest segment of direction (dx, dy) that fits in a ``width`` x ``height`` frame, in pixels.

    That is the chord through the frame centre: min(W / |cos a|, H / |sin a|).
    """
    norm = math.hypot(dx, dy)
    if norm == 0.0:
        return 0.0
    c, s = abs(dx) / norm, abs(dy) / norm
    lim_x = width / c if c > 0 else math.inf
    lim_y = height / s if s > 0 else math.inf
    return min(lim_x, lim_y)


def line_fill(x1: float, y1: float, x2: float, y2: float, width: int, height: int) -> float:
    """Length of the line over the longest possible line of the same slope in the frame, in [0, 1]."""
    longest = max_line_length(x2 - x1, y2 - y1, width, height)
    if longest == 0.0:
        return 0.0
    return min(1.0, math.hypot(x2 - x1, y2 - y1) / longest)


def distance_progress(d_prev: float, d: float, standoff_m: float, scale: float) -> float:
    """The ``-dD`` term: ``scale`` times the decrease of the distance error ``|D - D_standoff|``.

    Args:
        d_prev, d: UAV-turbine distance before and after the step, metres.
        standoff_m: the inspection stand-off distance in metres (0 gives the paper's plain -dD).
        scale: reward per metre.
    """
    return scale * (abs(d_prev - standoff_m) - abs(d - standoff_m))


@dataclass(frozen=True)
class StepInputs:
    """What the reward of one step needs (pixels in the RGB image, metres).

    Attributes:
        width, height: RGB image size in pixels.
        distance_m: UAV-turbine (hub) distance after the step.
        prev_distance_m: the same before the step.
        box: rotor box (x_min, y_min, x_max, y_max) in pixels, or None when not detected.
        edge: leading-edge line (x1, y1, x2, y2) in pixels, or None when none was found.
        collided: the UAV touched the turbine during the step.
        lost_target: the rotor is no longer detected.
        at_pose: the step ends at the inspection pose (stand-off distance, edge in the optimal region).
        too_close: the step ends closer to the rotor than the stand-off range allows.
    """

    width: int
    height: int
    distance_m: float
    prev_distance_m: float
    box: tuple[float, float, float, float] | None
    edge: tuple[float, float, float, float] | None
    collided: bool = False
    lost_target: bool = False
    at_pose: bool = False
    too_close: bool = False


def step_reward(x: StepInputs, cfg: RewardConfig) -> tuple[float, dict[str, float]]:
    """Reward of one step and its terms (for ``info["reward_terms"]``).

    Returns:
        (reward, terms) where terms holds ``w1``, ``w2``, ``center_rotor``, ``center_edge``,
        ``line_fill``, ``progress``, ``r_nav``, ``r_insp``, ``pose_bonus``, ``too_close``, ``step_cost``,
        ``collision``,
        ``lost_target`` and ``total``.
    """
    w1, w2 = dynamic_weights(x.distance_m, cfg.switch_distance_m, cfg.switch_sharpness)
    progress = distance_progress(x.prev_distance_m, x.distance_m, cfg.standoff_m, cfg.distance_scale)
    if x.box is not None:
        cx, cy = (x.box[0] + x.box[2]) / 2.0, (x.box[1] + x.box[3]) / 2.0
        c_rotor = center_score(cx, cy, x.width, x.height, cfg.region)
    else:
        c_rotor = cfg.missing_center
    if x.edge is not None:
        mx, my = (x.edge[0] + x.edge[2]) / 2.0, (x.edge[1] + x.edge[3]) / 2.0
        c_edge = center_score(mx, my, x.width, x.height, cfg.region)
        fill = line_fill(*x.edge, x.width, x.height)
    else:
        c_edge, fill = cfg.missing_center, 0.0
    r_nav = c_rotor + progress
    r_insp = c_edge + progress + cfg.line_fill_weight * fill
    collision = cfg.collision_penalty if x.collided else 0.0
    lost = cfg.lost_target_penalty if (x.lost_target and not x.collided) else 0.0
    pose = cfg.pose_bonus if (x.at_pose and not x.collided and not x.lost_target) else 0.0
    close = cfg.too_close_penalty if (x.too_close and not x.collided) else 0.0
    total = collision if x.collided else w1 * r_nav + w2 * r_insp + pose + close - cfg.step_cost + lost
    terms = {
        "w1": w1,
        "w2": w2,
        "center_rotor": c_rotor,
        "center_edge": c_edge,
        "line_fill": fill,
        "progress": progress,
        "r_nav": r_nav,
        "r_insp": r_insp,
        "pose_bonus": pose,
        "too_close": close,
        "step_cost": -cfg.step_cost,
        "collision": collision,
        "lost_target": lost,
        "total": total,
    }
    return float(total), terms


def center_grid(width: int, height: int, region: float) -> np.ndarray:
    """:func:`center_score` at every pixel centre of a ``width`` x ``height`` image, (height, width)."""
    xs = np.arange(width) + 0.5
    ys = np.arange(height) + 0.5
    return np.array([[center_score(x, y, width, height, region) for x in xs] for y in ys])
