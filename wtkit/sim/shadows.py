"""Turbine shadows on the ground plane, drawn into the (low-resolution) background.

The sky and ground are not pybullet geometry, so pybullet cannot cast shadows on them. Each
convex piece of each part is projected along the sun direction onto z=0 and then into the
image; the union of those polygons darkens the ground towards its ambient-only brightness.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from wtkit.sim.camera import CameraParams


def shadow_mask(
    cam: CameraParams,
    parts: list[tuple[np.ndarray, tuple[np.ndarray, ...]]],
    sun_dir: tuple[float, float, float],
    scale: int,
) -> np.ndarray | None:
    """(H/scale, W/scale) uint8 mask (1 = in a turbine's shadow on the plane z=0), or None if empty.

    Args:
        cam: camera.
        parts: ``(world_vertices (N, 3), convex pieces)`` per part.
        sun_dir: unit vector towards the sun (z > 0).
        scale: subsampling factor of the mask relative to the camera image.
    """
    lx, ly, lz = sun_dir
    if lz <= 0.02:
        return None
    h, w = cam.height // scale, cam.width // scale
    mask = np.zeros((h, w), np.uint8)
    drawn = False
    shift = 4
    for verts, pieces in parts:
        k = verts[:, 2:3] / lz
        ground = verts - k * np.array([lx, ly, lz])
        uv, depth = cam.project(ground)
        uv = (uv / scale - 0.5).astype(np.float32)  # canvas point k = centre of low-res pixel k
        for idx in pieces:
            if depth[idx].min() <= cam.near:
                continue
            hull = cv2.convexHull(uv[idx])[:, 0, :]
            lo, hi = hull.min(axis=0), hull.max(axis=0)
            if hi[0] < -1 or hi[1] < -1 or lo[0] > w or lo[1] > h:
                continue
            if max(hi[0] - lo[0], hi[1] - lo[1]) > 8 * max(w, h):  # grazing: far beyond the frame
                continue
            cv2.fillConvexPoly(mask, np.round(hull * (1 << shift)).astype(np.int32), 1, cv2.LINE_8, shift)
            drawn = True
    return mask if drawn else None


def shadow_factor(ambient: float, diffuse: float, sun_elevation_deg: float) -> float:
    """Brightness of shadowed ground relative to sunlit ground (ambient only vs ambient + sun)."""
    sun = max(math.sin(math.radians(sun_elevation_deg)), 0.0)
    return ambient / max(ambient + diffuse * sun, 1e-6)
