"""The 7 discrete actions of ``wtkit/TurbineInspection-v0``: set-point moves of a position-hold drone.

``actions="authors"`` (the authors' code): forward, backward, yaw right, yaw left, up, down, hover in
the body (heading) frame; ``actions="translate"`` (the AirSim example's set): +x, -x, +y, -y, +z, -z,
hover in the world frame. Translations are ``step_m`` long, yaws ``yaw_step_deg``.
"""

from __future__ import annotations

from wtkit.rl.config import EnvConfig
from wtkit.sim.drone import Drone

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


def action_names(actions: str) -> list[str]:
    """Names of the 7 discrete actions of an action set ("authors" or "translate")."""
    table = AUTHORS_ACTIONS if actions == "authors" else TRANSLATE_ACTIONS
    return [name for name, _ in table]


def move_setpoint(drone: Drone, cfg: EnvConfig, action: int) -> None:
    """Move ``drone``'s set-point by ``action`` (0-6) of ``cfg.actions``, sized by ``cfg.step_m`` and
    ``cfg.yaw_step_deg``; set-points stay above ``cfg.min_altitude_m``."""
    if cfg.actions == "authors":
        f, left, up, yaw = AUTHORS_ACTIONS[action][1]
        drone.move_body(f * cfg.step_m, left * cfg.step_m, up * cfg.step_m, yaw * cfg.yaw_step_deg, cfg.min_altitude_m)
    else:
        dx, dy, dz = TRANSLATE_ACTIONS[action][1]
        drone.move_world(dx * cfg.step_m, dy * cfg.step_m, dz * cfg.step_m, cfg.min_altitude_m)
