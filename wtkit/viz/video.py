"""Episode videos of a policy: the drone's camera with what it perceives, beside a top view of its path.

Each frame shows one observation of an episode (the start, then one per action): on the left the
camera image with the tracked rotor box, the leading-edge line and the optimal centring region;
on the right the x-y plane seen from above with the turbine's rotor, the stand-off band in front
of it, the path flown so far, the start point and the drone's heading; below, a line with the
step, the action that led there, the distance D to the rotor, the step's reward and the return.
The last frame, with the episode's outcome, is held for about a second.

Frames are RGB ``(H, W, 3)`` uint8 arrays; :func:`write_video` writes them as MP4 (OpenCV,
``mp4v``) or GIF (Pillow), atomically.
"""

from __future__ import annotations

import contextlib
import functools
import itertools
import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from wtkit.errors import ConfigError
from wtkit.fsio import atomic_open

VIDEO_FORMATS = ("mp4", "gif")
DEFAULT_FPS = 2.0
"""Frames per second: the env's ``render_fps``, one frame per action (2 s of flight each)."""
HOLD_S = 1.0
"""How long the last frame (with the outcome) is held."""
PANEL_PX = 360
"""Height of the camera and top-view panels (the camera image is scaled to it)."""
_BAR_PX = 32
_FOURCC = "mp4v"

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
_TMP_COUNTER = itertools.count()
_GIF_RESERVED = tuple(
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


# ------------------------------------------------------------------------------------------- frames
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


# ------------------------------------------------------------------------------------------ writers
def hold_frames(fps: float = DEFAULT_FPS, hold_s: float = HOLD_S) -> int:
    """How many extra copies of the last frame hold it for ``hold_s`` seconds (at least 1)."""
    return max(1, int(round(fps * hold_s)))


def check_video_format(fmt: str) -> str:
    """Refuse a format this machine cannot write, before any work: ``fmt`` unchanged.

    Raises:
        ConfigError: not one of :data:`VIDEO_FORMATS`, no MP4 encoder in this OpenCV build, or no Pillow for GIF.
    """
    if fmt not in VIDEO_FORMATS:
        raise ConfigError(f"video_format: {fmt!r} is not a video format (expected {' or '.join(VIDEO_FORMATS)})")
    if fmt == "gif":
        try:
            import PIL.Image  # noqa: F401
        except ImportError:
            raise ConfigError("video_format: gif needs Pillow (pip install pillow), or use mp4") from None
    elif not _mp4_works():
        raise ConfigError(f"video_format: this OpenCV build cannot write MP4 ({_FOURCC!r} codec); use gif")
    return fmt


@functools.lru_cache(maxsize=1)
def _mp4_works() -> bool:
    """Whether OpenCV writes a two-frame ``mp4v`` MP4 that it can read back (tried once per process)."""
    with tempfile.TemporaryDirectory() as folder:
        probe = os.path.join(folder, "probe.mp4")
        frames = [np.zeros((16, 16, 3), np.uint8), np.full((16, 16, 3), 255, np.uint8)]
        return _encode_mp4(probe, frames, 2.0) and _mp4_frame_count(probe) == 2


def _encode_mp4(path: str, frames: Sequence[np.ndarray], fps: float) -> bool:
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*_FOURCC), float(fps), (w, h))
    if not writer.isOpened():
        return False
    try:
        for f in frames:
            writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    finally:
        writer.release()
    return True


def _mp4_frame_count(path: str) -> int:
    cap = cv2.VideoCapture(path)
    try:
        return int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else -1
    finally:
        cap.release()


def write_video(
    path: str | os.PathLike,
    frames: Sequence[np.ndarray],
    fps: float = DEFAULT_FPS,
    hold_s: float = HOLD_S,
    fmt: str | None = None,
) -> Path:
    """Write RGB frames as a video, the last one held ``hold_s`` seconds; atomically; returns the path.

    Args:
        path: the video file (its folder is created).
        frames: RGB ``(H, W, 3)`` uint8 frames of one size.
        fps: frames per second.
        hold_s: how long the last frame stays (MP4: :func:`hold_frames` extra copies of it; GIF:
            one frame shown that much longer).
        fmt: ``mp4`` or ``gif``; default: from the file's suffix.

    Raises:
        ConfigError: a format this machine cannot write.
        ValueError: no frames, or frames of different sizes.
    """
    path = Path(path)
    fmt = check_video_format(fmt or path.suffix.lstrip(".").lower())
    if not frames:
        raise ValueError("write_video: no frames")
    shape = frames[0].shape
    if len(shape) != 3 or shape[2] != 3 or any(f.shape != shape for f in frames):
        raise ValueError(f"write_video: frames must be (H, W, 3) of one size, got {sorted({f.shape for f in frames})}")
    hold = hold_frames(fps, hold_s)
    if fmt == "gif":
        return _write_gif(path, frames, fps, hold)
    return _write_mp4(path, frames, fps, hold)


def _gif_frame(frame: np.ndarray) -> Any:
    """A 256-colour image of ``frame`` whose palette keeps the drawing colours exact.

    A palette fitted to the whole frame alone merges colours of small areas (the drone's red dot
    becomes a shade of the edge's magenta): the drawing colours are reserved first, the rest of the
    palette is fitted to the image.
    """
    from PIL import Image

    im = Image.fromarray(np.ascontiguousarray(frame, dtype=np.uint8))
    fitted = im.quantize(256 - len(_GIF_RESERVED), method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
    colours = [c for rgb in _GIF_RESERVED for c in rgb] + list(fitted.getpalette() or [])
    palette = Image.new("P", (1, 1))
    palette.putpalette((colours + [0] * 768)[:768])
    return im.quantize(palette=palette, dither=Image.Dither.NONE)


def _write_gif(path: Path, frames: Sequence[np.ndarray], fps: float, hold: int) -> Path:
    ms = int(round(1000.0 / fps))
    images = [_gif_frame(f) for f in frames]
    durations = [ms] * (len(images) - 1) + [ms * (1 + hold)]
    with atomic_open(path) as fh:
        images[0].save(fh, format="GIF", save_all=True, append_images=images[1:], duration=durations, loop=0)
    return path


def _write_mp4(path: Path, frames: Sequence[np.ndarray], fps: float, hold: int) -> Path:
    # OpenCV picks the container from the file name: the temporary keeps the .mp4 suffix
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = os.path.join(path.parent, f".{path.name}.{os.getpid()}-{next(_TMP_COUNTER)}.tmp{path.suffix}")
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))  # the umask's permissions
    try:
        expected = len(frames) + hold
        if not _encode_mp4(tmp, [*frames, *[frames[-1]] * hold], fps):
            raise ConfigError(f"video_format: this OpenCV build cannot write MP4 ({_FOURCC!r} codec); use gif")
        got = _mp4_frame_count(tmp)
        if got != expected:
            raise OSError(f"{path}: the MP4 written reads back as {got} frames, expected {expected}")
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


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
