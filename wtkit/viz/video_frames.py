"""Frames of an episode video: the drone's camera with what it perceives, beside a top view of its path.

A frame shows one observation of an episode: on the left the camera image with the tracked rotor
box, the leading-edge line and the optimal centring region; on the right the x-y plane seen from
above with the turbine's rotor, the stand-off band in front of it, the path flown so far, the
start point and the drone's heading; below, a line with the step, the action that led there, the
distance D to the rotor, the step's reward and the return; on the last frame, the episode's outcome.

Frames are RGB ``(H, W, 3)`` uint8 arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

PANEL_PX = 360
"""Height of the camera and top-view panels (the camera image is scaled to it)."""
_BAR_PX = 32

OUTCOMES: dict[str, tuple[str, tuple[int, int, int]]] = {
    "success": ("SUCCESS", (30, 170, 60)),
    "collision": ("COLLISION", (210, 40, 40)),
    "lost": ("TARGET LOST", (230, 130, 20)),
    "step cap": ("STEP CAP", (110, 110, 110)),
}
"""Outcome of an episode -> (banner text, RGB colour)."""

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_BOX_RGB = (40, 230, 40)
_EDGE_RGB = (255, 40, 255)
_PATH_RGB = (40, 90, 200)
_DRONE_RGB = (200, 30, 30)
_START_RGB = (0, 140, 0)
_TURBINE_RGB = (50, 50, 50)
_BAND_RGB = (214, 238, 214)
_GRID_RGB = (222, 222, 222)
DRAWING_COLOURS = tuple(
    dict.fromkeys(
        (_BOX_RGB, _EDGE_RGB, _PATH_RGB, _DRONE_RGB, _START_RGB, _TURBINE_RGB, _BAND_RGB, _GRID_RGB)
        + ((250, 250, 250), (255, 255, 255), (28, 28, 28), (240, 240, 240), (60, 60, 60), (255, 90, 90))
        + tuple(c for _, c in OUTCOMES.values())
    )
)
"""Colours the frames draw with: kept exact in a GIF's 256-colour palettes."""


@dataclass(frozen=True)
class TurbinePlan:
    """The main turbine seen from above (world metres): what the top view draws."""

    hub_xy: tuple[float, float]
    axis_xy: tuple[float, float]
    """Horizontal unit vector the rotor faces (from the hub toward the upwind side)."""
    rotor_radius_m: float
    standoff_range_m: tuple[float, float] | None = None
    """Stand-off distances drawn as a band in front of the rotor plane (None: no band)."""

    @classmethod
    def of(
        cls,
        hub_xyz: Sequence[float],
        rotor_axis: Sequence[float],
        rotor_radius_m: float,
        standoff_range_m: tuple[float, float] | None = None,
    ) -> TurbinePlan:
        """From a turbine's hub position, rotor axis (3-D, any length) and rotor radius."""
        ax, ay = float(rotor_axis[0]), float(rotor_axis[1])
        norm = math.hypot(ax, ay) or 1.0
        band = None if standoff_range_m is None else (float(standoff_range_m[0]), float(standoff_range_m[1]))
        return cls((float(hub_xyz[0]), float(hub_xyz[1])), (ax / norm, ay / norm), float(rotor_radius_m), band)


@dataclass(frozen=True)
class VideoStep:
    """One observation of an episode: the camera image and what the frame writes about it."""

    rgb: np.ndarray
    step: int
    position: tuple[float, float, float]
    yaw: float
    distance_m: float
    box: tuple[float, float, float, float] | None
    edge: tuple[float, float, float, float] | None
    at_pose: bool = False
    action: str | None = None
    """The action that led to this observation (None: the start)."""
    reward: float = 0.0
    ret: float = 0.0
    """Return up to and including this step."""


def _even(n: float) -> int:
    return max(2, int(round(n / 2.0)) * 2)


def frame_size(width: int, height: int, panel_px: int = PANEL_PX) -> tuple[int, int]:
    """``(width, height)`` in pixels of the frames for a ``width`` x ``height`` camera."""
    return _even(width * panel_px / height) + _even(panel_px), _even(panel_px) + _BAR_PX


def _text(img: np.ndarray, text: str, org: tuple[int, int], scale: float, rgb: tuple[int, int, int],
          thickness: int = 1, backdrop: str | None = None) -> None:
    """``text`` with its baseline at ``org``; ``backdrop`` "dark" or "light": on a box that keeps it legible."""
    if backdrop is not None:
        (tw, th), base = cv2.getTextSize(text, _FONT, scale, thickness)
        x0, y0 = max(org[0] - 3, 0), max(org[1] - th - 3, 0)
        x1, y1 = min(org[0] + tw + 3, img.shape[1]), min(org[1] + base + 1, img.shape[0])
        if x1 > x0 and y1 > y0:
            box = img[y0:y1, x0:x1].astype(np.float32)
            img[y0:y1, x0:x1] = (box * 0.35 if backdrop == "dark" else 0.25 * box + 0.75 * 250.0).astype(np.uint8)
    cv2.putText(img, text, org, _FONT, scale, rgb, thickness, cv2.LINE_AA)


def _dashed_line(img: np.ndarray, p: tuple[float, float], q: tuple[float, float], rgb: tuple[int, int, int],
                 dash: float = 6.0) -> None:
    length = math.hypot(q[0] - p[0], q[1] - p[1])
    n = max(1, int(length // (2 * dash)))
    for i in range(n):
        a, b = (2 * i) / (2 * n), (2 * i + 1) / (2 * n)
        p0 = (int(round(p[0] + a * (q[0] - p[0]))), int(round(p[1] + a * (q[1] - p[1]))))
        p1 = (int(round(p[0] + b * (q[0] - p[0]))), int(round(p[1] + b * (q[1] - p[1]))))
        cv2.line(img, p0, p1, rgb, 1, cv2.LINE_AA)


def camera_panel(step: VideoStep, panel_px: int = PANEL_PX, region: float | None = None) -> np.ndarray:
    """The camera image scaled to ``panel_px`` high, with the rotor box, the leading edge and the optimal region."""
    h, w = step.rgb.shape[:2]
    out_w, out_h = _even(w * panel_px / h), _even(panel_px)
    interp = cv2.INTER_AREA if out_h < h else cv2.INTER_LINEAR
    img = np.ascontiguousarray(cv2.resize(step.rgb, (out_w, out_h), interpolation=interp))
    sx, sy = out_w / w, out_h / h
    if region is not None:
        x0, x1 = out_w / 2 * (1 - region), out_w / 2 * (1 + region)
        y0, y1 = out_h / 2 * (1 - region), out_h / 2 * (1 + region)
        for p, q in (((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)), ((x0, y1), (x0, y0))):
            _dashed_line(img, p, q, (235, 235, 235))
    if step.box is not None:
        b = step.box
        p0 = (int(round(b[0] * sx)), int(round(b[1] * sy)))
        p1 = (int(round(b[2] * sx)) - 1, int(round(b[3] * sy)) - 1)
        cv2.rectangle(img, p0, p1, _BOX_RGB, 2, cv2.LINE_AA)
        label_y = p0[1] - 6 if p0[1] >= 20 else p0[1] + 18  # above the box, or inside it at the top border
        _text(img, "rotor box", (max(p0[0], 0) + 4, label_y), 0.45, _BOX_RGB, backdrop="dark")
    if step.edge is not None:
        e = step.edge
        cv2.line(img, (int(round(e[0] * sx)), int(round(e[1] * sy))), (int(round(e[2] * sx)), int(round(e[3] * sy))),
                 _EDGE_RGB, 3, cv2.LINE_AA)
    notes = [("no rotor detected", (255, 90, 90))] if step.box is None else []
    if step.edge is not None:
        notes.append(("leading edge", _EDGE_RGB))
    if step.at_pose:
        notes.append(("at inspection pose", _BOX_RGB))
    for k, (note, rgb) in enumerate(reversed(notes)):
        _text(img, note, (8, out_h - 10 - 20 * k), 0.45, rgb, backdrop="dark")
    return img


def top_view_bounds(positions: Sequence[Sequence[float]], turbine: TurbinePlan) -> tuple[float, float, float]:
    """``(cx, cy, span)``: a square of the x-y plane (m) that holds the path, the hub and the stand-off band's middle.

    The rotor's ends may lie outside (a large rotor would shrink a short path to a few pixels).
    """
    hub, ax = np.asarray(turbine.hub_xy, dtype=np.float64), np.asarray(turbine.axis_xy, dtype=np.float64)
    pts = [np.asarray(p[:2], dtype=np.float64) for p in positions] + [hub]
    if turbine.standoff_range_m is not None:
        pts.append(hub + ax * turbine.standoff_range_m[1])
    arr = np.asarray(pts)
    lo, hi = arr.min(axis=0), arr.max(axis=0)
    span = max(float(max(hi - lo)) * 1.2 + 20.0, 40.0)
    centre = (lo + hi) / 2.0
    return float(centre[0]), float(centre[1]), span


def _rotor_ends(t: TurbinePlan) -> list[np.ndarray]:
    hub, ax = np.asarray(t.hub_xy), np.asarray(t.axis_xy)
    side = np.array([-ax[1], ax[0]])
    return [hub + side * t.rotor_radius_m, hub - side * t.rotor_radius_m]


def _band_corners(t: TurbinePlan) -> list[np.ndarray]:
    assert t.standoff_range_m is not None
    ax = np.asarray(t.axis_xy)
    a, b = _rotor_ends(t)
    lo, hi = t.standoff_range_m
    return [a + ax * lo, b + ax * lo, b + ax * hi, a + ax * hi]


def _nice_step(span: float) -> float:
    raw = span / 6.0
    mag = 10.0 ** math.floor(math.log10(raw))
    return next(m * mag for m in (1.0, 2.0, 5.0, 10.0) if m * mag >= raw)


def top_view_panel(
    path_xy: Sequence[Sequence[float]],
    yaw: float,
    turbine: TurbinePlan,
    bounds: tuple[float, float, float],
    panel_px: int = PANEL_PX,
    outcome: str | None = None,
) -> np.ndarray:
    """The x-y plane from above (x right, y up): grid, stand-off band, rotor, path so far, start and heading."""
    size = _even(panel_px)
    img = np.full((size, size, 3), 250, np.uint8)
    cx, cy, span = bounds
    scale = size / span

    def px(p: Sequence[float]) -> tuple[int, int]:
        return int(round((p[0] - cx) * scale + size / 2)), int(round(size / 2 - (p[1] - cy) * scale))

    step = _nice_step(span)
    for k in range(math.floor((cx - span / 2) / step), math.ceil((cx + span / 2) / step) + 1):
        x = px((k * step, cy))[0]
        cv2.line(img, (x, 0), (x, size - 1), _GRID_RGB, 1)
    for k in range(math.floor((cy - span / 2) / step), math.ceil((cy + span / 2) / step) + 1):
        y = px((cx, k * step))[1]
        cv2.line(img, (0, y), (size - 1, y), _GRID_RGB, 1)
    if turbine.standoff_range_m is not None:
        cv2.fillPoly(img, [np.asarray([px(c) for c in _band_corners(turbine)], np.int32)], _BAND_RGB, cv2.LINE_AA)
    a, b = _rotor_ends(turbine)
    cv2.line(img, px(a), px(b), _TURBINE_RGB, 4, cv2.LINE_AA)
    hub = np.asarray(turbine.hub_xy)
    nacelle = hub - np.asarray(turbine.axis_xy) * max(turbine.rotor_radius_m * 0.18, 3.0)
    cv2.line(img, px(hub), px(nacelle), _TURBINE_RGB, 6, cv2.LINE_AA)
    cv2.circle(img, px(hub), 4, _TURBINE_RGB, -1, cv2.LINE_AA)
    pts = [px(p) for p in path_xy]
    if len(pts) > 1:
        cv2.polylines(img, [np.asarray(pts, np.int32)], False, _PATH_RGB, 2, cv2.LINE_AA)
    for p in pts[1:-1]:
        cv2.circle(img, p, 2, _PATH_RGB, -1, cv2.LINE_AA)
    s = pts[0]
    cv2.rectangle(img, (s[0] - 5, s[1] - 5), (s[0] + 5, s[1] + 5), _START_RGB, 2)
    _text(img, "start", (s[0] + 8, s[1] - 6), 0.42, _START_RGB, backdrop="light")
    end = pts[-1]
    head = (int(round(end[0] + 26 * math.cos(yaw))), int(round(end[1] - 26 * math.sin(yaw))))
    cv2.arrowedLine(img, end, head, _DRONE_RGB, 2, cv2.LINE_AA, tipLength=0.35)
    cv2.circle(img, end, 5, _DRONE_RGB, -1, cv2.LINE_AA)
    if outcome == "collision":
        cv2.drawMarker(img, end, OUTCOMES["collision"][1], cv2.MARKER_TILTED_CROSS, 18, 2, cv2.LINE_AA)
    _text(img, "top view (x right, y up)", (8, 18), 0.42, (60, 60, 60), backdrop="light")
    _text(img, f"grid {step:g} m", (8, size - 10), 0.42, (60, 60, 60), backdrop="light")
    cv2.line(img, (0, 0), (0, size - 1), (180, 180, 180), 1)
    return img


def _signed(v: float) -> str:
    return f"{v:+.2f}"


def compose_frame(
    step: VideoStep,
    path_xy: Sequence[Sequence[float]],
    turbine: TurbinePlan,
    bounds: tuple[float, float, float],
    max_steps: int,
    region: float | None = None,
    outcome: str | None = None,
    panel_px: int = PANEL_PX,
) -> np.ndarray:
    """One video frame: camera panel | top view, over a line of step, action, distance, reward and return."""
    cam = camera_panel(step, panel_px, region)
    top = top_view_panel(path_xy, step.yaw, turbine, bounds, panel_px, outcome)
    frame = np.zeros((cam.shape[0] + _BAR_PX, cam.shape[1] + top.shape[1], 3), np.uint8)
    frame[: cam.shape[0], : cam.shape[1]] = cam
    frame[: top.shape[0], cam.shape[1] :] = top
    frame[cam.shape[0] :] = (28, 28, 28)
    action = "start" if step.action is None else step.action
    line = f"step {step.step}/{max_steps}   {action}   D {step.distance_m:.1f} m"
    if step.action is not None:
        line += f"   reward {_signed(step.reward)}   return {_signed(step.ret)}"
    _text(frame, line, (10, frame.shape[0] - 11), 0.5, (240, 240, 240))
    if outcome is not None:
        label, rgb = OUTCOMES.get(outcome, (outcome.upper(), (110, 110, 110)))
        w = cam.shape[1]
        y0, y1 = cam.shape[0] // 2 - 30, cam.shape[0] // 2 + 30
        band = frame[y0:y1, :w].astype(np.float32)
        frame[y0:y1, :w] = (0.35 * band + 0.65 * np.asarray(rgb, np.float32)).astype(np.uint8)
        (tw, th), _ = cv2.getTextSize(label, _FONT, 1.1, 2)
        _text(frame, label, ((w - tw) // 2, (y0 + y1 + th) // 2), 1.1, (255, 255, 255), 2)
        (bw, _), _ = cv2.getTextSize(label, _FONT, 0.5, 1)
        _text(frame, label, (frame.shape[1] - bw - 10, frame.shape[0] - 11), 0.5, rgb, 1)
    return frame


__all__ = [
    "DRAWING_COLOURS",
    "OUTCOMES",
    "PANEL_PX",
    "TurbinePlan",
    "VideoStep",
    "camera_panel",
    "compose_frame",
    "frame_size",
    "top_view_bounds",
    "top_view_panel",
]
