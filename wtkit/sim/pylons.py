"""Electricity pylons and power lines: unlabelled distractors drawn into the rendered image.

Wind farms stand beside transmission lines, and from a distance a lattice pylon with its cross-arms
looks like a small rotor on a tower. A power line here is a row of lattice pylons along a straight
route with sagging conductors between neighbours. Its members and wires are line segments in world
coordinates, projected with the camera, hazed by their distance and drawn anti-aliased with an
opacity that follows their width in pixels (a 30 mm conductor 300 m away is a faint trace, as in
a photograph). A per-pixel depth test against the rendered turbine parts puts them in front of or
behind the turbines. They carry no label: they are what the detector must learn to ignore. They
are not pybullet bodies, so they neither collide nor appear in the depth and segmentation images.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from wtkit.sim.camera import CameraParams

_SHIFT = 4  # fixed-point bits of the line end points given to cv2.line (1/16 pixel)
_WIRE_POINTS = 12  # points per conductor span
_STEEL, _WIRE = 0, 1


@dataclass(frozen=True)
class PylonParams:
    """One power line: lattice pylons along a straight route and the conductors between them.

    Attributes:
        positions_xy: ``((x, y), ...)`` pylon feet in route order (m, on the ground z=0).
        heading_deg: direction of the route (degrees, 0 = +x).
        height_m: pylon height (the earth-wire peak).
        base_half_width_m: half the side of the square footing.
        arm_levels: heights of the cross-arms as fractions of ``height_m``.
        arm_half_length_m: length of each cross-arm from the route axis, one per level.
        sag: conductor sag at mid-span as a fraction of the span.
        steel_colour: linear RGB (0-1) of the galvanised lattice.
        wire_colour: linear RGB (0-1) of the conductors.
        links: for each pylon after the first, whether conductors join it to the previous one.
    """

    positions_xy: tuple[tuple[float, float], ...]
    heading_deg: float
    height_m: float
    base_half_width_m: float
    arm_levels: tuple[float, ...]
    arm_half_length_m: tuple[float, ...]
    sag: float
    steel_colour: tuple[float, float, float]
    wire_colour: tuple[float, float, float]
    links: tuple[bool, ...]


def _lattice(p: PylonParams, foot: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], list[np.ndarray]]:
    """``((a, b, width_m), attach)``: one pylon's members and its conductor attachment points."""
    h, b0 = p.height_m, p.base_half_width_m
    route = math.radians(p.heading_deg)
    ex = np.array([math.cos(route), math.sin(route), 0.0])
    ey = np.array([-math.sin(route), math.cos(route), 0.0])
    ez = np.array([0.0, 0.0, 1.0])
    z_top, b_top = 0.92 * h, 0.25 * b0
    levels = z_top * (np.arange(8) / 7.0) ** 0.85

    def half_width(z: float) -> float:
        return b_top + (b0 - b_top) * (1.0 - z / z_top) ** 1.6

    def corners(z: float) -> np.ndarray:
        w = half_width(z)
        return np.array([foot + sx * w * ex + sy * w * ey + z * ez for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))])

    a: list[np.ndarray] = []
    b: list[np.ndarray] = []
    width: list[float] = []
    leg, brace = 0.012 * h, 0.004 * h

    def seg(p0: np.ndarray, p1: np.ndarray, w: float) -> None:
        a.append(p0)
        b.append(p1)
        width.append(w)

    rings = [corners(float(z)) for z in levels]
    for lower, upper in zip(rings, rings[1:], strict=False):
        for i in range(4):
            j = (i + 1) % 4
            seg(lower[i], upper[i], leg)  # corner leg
            seg(lower[i], upper[j], brace)  # X bracing of the face
            seg(lower[j], upper[i], brace)
            seg(upper[i], upper[j], brace)  # horizontal strut
    peak = foot + h * ez
    for c in rings[-1]:
        seg(c, peak, brace * 1.5)
    attach = [peak]
    for level, length in zip(p.arm_levels, p.arm_half_length_m, strict=True):
        za = level * h
        top, bottom = corners(za), corners(za - 0.05 * h)
        for side, (i, j) in ((1.0, (0, 1)), (-1.0, (2, 3))):
            tip = foot + side * length * ey + za * ez
            for c in (top[i], top[j], bottom[i], bottom[j]):
                seg(c, tip, brace * 1.5)
            hang = tip - 0.04 * h * ez  # insulator string
            seg(tip, hang, brace)
            attach.append(hang)
    return (np.asarray(a), np.asarray(b), np.asarray(width)), attach


def segments(p: PylonParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(a, b, width_m, kind)``: (N, 3) end points, (N,) widths and kinds (0 steel, 1 wire)."""
    parts_a, parts_b, parts_w, parts_k = [], [], [], []
    previous: list[np.ndarray] | None = None
    for k, (x, y) in enumerate(p.positions_xy):
        (a, b, w), attach = _lattice(p, np.array([x, y, 0.0]))
        parts_a.append(a)
        parts_b.append(b)
        parts_w.append(w)
        parts_k.append(np.full(len(w), _STEEL))
        if previous is not None and p.links[k - 1]:
            s = np.linspace(0.0, 1.0, _WIRE_POINTS)[:, None]
            for i, (p0, p1) in enumerate(zip(previous, attach, strict=True)):
                span = float(np.linalg.norm(p1[:2] - p0[:2]))
                curve = p0 + s * (p1 - p0) - np.array([0.0, 0.0, 4.0 * p.sag * span]) * s * (1.0 - s)
                parts_a.append(curve[:-1])
                parts_b.append(curve[1:])
                parts_w.append(np.full(len(curve) - 1, 0.02 if i == 0 else 0.035))
                parts_k.append(np.full(len(curve) - 1, _WIRE))
        previous = attach
    return (np.concatenate(parts_a), np.concatenate(parts_b), np.concatenate(parts_w),
            np.concatenate(parts_k))


def draw_pylons(
    rgb: np.ndarray,
    cam: CameraParams,
    p: PylonParams,
    beta_per_m: float,
    airlight: np.ndarray,
    light_rgb: np.ndarray,
    body_idx: np.ndarray,
    body_depth: np.ndarray,
) -> None:
    """Draw the power line into ``rgb`` (H, W, 3 uint8, in place), hidden behind nearer bodies.

    Args:
        rgb: the image with the background and the turbines' pixels.
        cam: the camera the image was rendered with.
        p: the power line.
        beta_per_m: haze extinction coefficient; ``airlight`` (3,) the haze colour (0-255).
        light_rgb: (3,) light factor of the scene (the ground's, :func:`~wtkit.sim.background.ground_light`).
        body_idx, body_depth: flat pixel indices of the rendered bodies and their planar depth (m).
    """
    a, b, width, kind = segments(p)
    h, w = rgb.shape[:2]
    r = cam.rotation()
    eye = np.asarray(cam.position, dtype=np.float64)
    ca, cb = (a - eye) @ r.T, (b - eye) @ r.T
    da, db = -ca[:, 2], -cb[:, 2]
    near = max(float(cam.near), 0.1)
    keep = (da > near) | (db > near)
    ca, cb, da, db, width, kind = ca[keep], cb[keep], da[keep], db[keep], width[keep], kind[keep]
    # clip each segment to the near plane
    for c0, d0, c1, d1 in ((ca, da, cb, db), (cb, db, ca, da)):
        behind = d0 <= near
        if behind.any():
            t = ((near - d0[behind]) / (d1[behind] - d0[behind]))[:, None]
            c0[behind] = c0[behind] + t * (c1[behind] - c0[behind])
            d0[behind] = near
    f = cam.focal_px()
    ua = np.stack([w / 2 + f * ca[:, 0] / da, h / 2 - f * ca[:, 1] / da], -1)
    ub = np.stack([w / 2 + f * cb[:, 0] / db, h / 2 - f * cb[:, 1] / db], -1)
    lo, hi = np.minimum(ua, ub), np.maximum(ua, ub)
    onscreen = (hi[:, 0] >= -2) & (lo[:, 0] <= w + 2) & (hi[:, 1] >= -2) & (lo[:, 1] <= h + 2)
    if not onscreen.any():
        return
    ua, ub, width, kind = ua[onscreen], ub[onscreen], width[onscreen], kind[onscreen]
    cm = 0.5 * (ca[onscreen] + cb[onscreen])
    depth = 0.5 * (da[onscreen] + db[onscreen])
    wpx = f * width / depth
    opacity = np.clip(wpx, 0.0, 1.0)
    trans = np.exp(-beta_per_m * np.linalg.norm(cm, axis=1))[:, None]
    base = np.where((kind == _STEEL)[:, None], np.asarray(p.steel_colour), np.asarray(p.wire_colour))
    colour = (base * light_rgb * 255.0) * trans + np.asarray(airlight, np.float64) * (1.0 - trans)
    alpha = np.zeros((h, w), np.uint8)
    paint = np.zeros((h, w, 3), np.uint8)
    layer_depth = np.full((h, w), np.inf, np.float32)
    scale = float(1 << _SHIFT)
    pa = np.clip(np.round(ua * scale), -(2**30), 2**30).astype(np.int64)
    pb = np.clip(np.round(ub * scale), -(2**30), 2**30).astype(np.int64)
    for i in np.argsort(-depth, kind="stable"):  # far to near: nearer members drawn last
        level = int(round(255.0 * opacity[i]))
        if level < 3:
            continue
        thick = max(1, int(round(wpx[i])))
        p0, p1 = (int(pa[i, 0]), int(pa[i, 1])), (int(pb[i, 0]), int(pb[i, 1]))
        cv2.line(alpha, p0, p1, level, thick, cv2.LINE_AA, _SHIFT)
        cv2.line(paint, p0, p1, tuple(float(c) for c in colour[i]), thick + 1, cv2.LINE_8, _SHIFT)
        cv2.line(layer_depth, p0, p1, float(depth[i]), thick + 1, cv2.LINE_8, _SHIFT)
    drawn = np.flatnonzero(alpha.reshape(-1))
    if drawn.size == 0:
        return
    bodies = np.full(h * w, np.inf, np.float32)
    bodies[body_idx] = body_depth
    drawn = drawn[layer_depth.reshape(-1)[drawn] < bodies[drawn]]
    flat = rgb.reshape(-1, 3)
    k = (alpha.reshape(-1)[drawn].astype(np.float32) / 255.0)[:, None]
    mixed = flat[drawn].astype(np.float32) * (1.0 - k) + paint.reshape(-1, 3)[drawn].astype(np.float32) * k
    flat[drawn] = np.clip(np.round(mixed), 0, 255).astype(np.uint8)
