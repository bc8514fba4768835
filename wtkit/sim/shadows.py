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
        parts: ``(world_vertices (N, 3), convex pieces)`` per part or turbine; each piece is a
            contiguous vertex-index range (consecutive mesh rings).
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
    sun = np.array([lx, ly, lz])
    for verts, pieces in parts:
        if not len(pieces):
            continue
        ground = verts - (verts[:, 2:3] / lz) * sun
        uv, depth = cam.project(ground)
        uv = (uv / scale - 0.5).astype(np.float32)  # canvas point k = centre of low-res pixel k
        # per piece: closest depth and bounding box, to drop pieces behind, outside or grazing
        bounds = np.array([(int(idx[0]), int(idx[-1]) + 1) for idx in pieces], np.int64).reshape(-1)
        pad_d = np.append(depth, np.inf)
        pad_uv = np.vstack([uv, np.zeros((1, 2), np.float32)])
        near_d = np.minimum.reduceat(pad_d, bounds)[::2]
        lo = np.minimum.reduceat(pad_uv, bounds)[::2]
        hi = np.maximum.reduceat(pad_uv, bounds)[::2]
        ext = (hi - lo).max(axis=1)
        keep = (
            (near_d > cam.near)
            & (hi[:, 0] >= -1)
            & (hi[:, 1] >= -1)
            & (lo[:, 0] <= w)
            & (lo[:, 1] <= h)
            & (ext <= 8 * max(w, h))  # grazing sun: a shadow far beyond the frame
        )
        for k in np.flatnonzero(keep):
            a, b = bounds[2 * k], bounds[2 * k + 1]
            hull = cv2.convexHull(uv[a:b])[:, 0, :]
            cv2.fillConvexPoly(mask, np.round(hull * (1 << shift)).astype(np.int32), 1, cv2.LINE_8, shift)
            drawn = True
    return mask if drawn else None


def shadow_factor(ambient: float, diffuse: float, sun_elevation_deg: float) -> float:
    """Brightness of shadowed ground relative to sunlit ground (ambient only vs ambient + sun)."""
    sun = max(math.sin(math.radians(sun_elevation_deg)), 0.0)
    return ambient / max(ambient + diffuse * sun, 1e-6)
