"""Amodal silhouettes: project part triangles and rasterise them with OpenCV (no extra render).

Occlusion is ignored on purpose: the result is the full (amodal) silhouette of an object,
including the part outside the image, on a canvas covering the object's projected extent
(supersampled when small, downscaled when huge). Pixels are counted at their centres, as the
renderer does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from wtkit.sim.camera import CameraParams

MAX_CANVAS = 2048  # longest canvas side (pixels) before the canvas is downscaled


@dataclass(frozen=True)
class Silhouette:
    """Amodal extent of one object.

    Attributes:
        box: (x1, y1, x2, y2) float pixels of the full silhouette (may extend outside the image).
        px: silhouette pixel count including pixels outside the image.
        px_in_frame: silhouette pixel count inside the image.
    """

    box: tuple[float, float, float, float]
    px: int
    px_in_frame: int


def part_polygons(
    cam: CameraParams, world_vertices: np.ndarray, pieces: tuple[np.ndarray, ...]
) -> list[np.ndarray]:
    """Projected convex hulls (each (K, 2) float32 pixels) of a part's pieces in front of the camera.

    Args:
        cam: camera.
        world_vertices: (N, 3) world vertices of the part.
        pieces: vertex-index groups whose convex hulls cover the part (see ``Mesh.convex_pieces``).
            A piece with a vertex closer than the near plane is dropped.
    """
    uv, depth = cam.project(world_vertices)
    uv = uv.astype(np.float32)
    out = []
    for idx in pieces:
        if depth[idx].min() <= cam.near:
            continue
        out.append(cv2.convexHull(uv[idx])[:, 0, :])
    return out


def rasterise(cam: CameraParams, polygons: list[np.ndarray]) -> Silhouette | None:
    """Rasterise the union of convex polygons (pixels); ``None`` when there are none."""
    if not polygons:
        return None
    pts = np.concatenate(polygons)
    x1, y1 = pts.min(axis=0)
    x2, y2 = pts.max(axis=0)
    w, h = cam.width, cam.height
    box = (float(x1), float(y1), float(x2), float(y2))
    if x2 < 0 or y2 < 0 or x1 > w or y1 > h:
        return Silhouette(box, 0, 0)
    ox, oy = math.floor(x1), math.floor(y1)
    ext = max(math.ceil(x2) - ox, math.ceil(y2) - oy, 1)
    # supersample small canvases: OpenCV fills every pixel an edge touches, which would
    # inflate thin blades; sampling pixel centres on a finer grid keeps that below 1/ss pixel.
    ss = next(
        (k for k, lim in ((8, 128), (4, 256), (2, 512), (1, MAX_CANVAS)) if ext <= lim), MAX_CANVAS / ext
    )
    cw, ch = int(math.ceil((math.ceil(x2) - ox) * ss)) + 1, int(math.ceil((math.ceil(y2) - oy) * ss)) + 1
    canvas = np.zeros((ch, cw), np.uint8)
    shift = 4  # sub-pixel bits of cv2.fillConvexPoly
    offset = np.array([ox + 0.5, oy + 0.5], np.float32)  # canvas point 0 = centre of pixel (ox, oy)
    fixed = np.round((pts - offset) * (ss * (1 << shift))).astype(np.int32)
    ends = np.cumsum([len(q) for q in polygons]).tolist()
    start = 0
    for end in ends:
        cv2.fillConvexPoly(canvas, fixed[start:end], 1, cv2.LINE_8, shift)
        start = end
    # image pixels [0, w) x [0, h) in canvas pixel indices
    if ss >= 1:
        k = int(ss)
        samples = canvas[::k, ::k]  # one sample per image pixel, at its centre
        total = cv2.countNonZero(samples)
        inside = cv2.countNonZero(samples[max(-oy, 0) : max(h - oy, 0), max(-ox, 0) : max(w - ox, 0)])
        area = 1.0
    else:
        total = cv2.countNonZero(canvas)
        iy0, iy1 = int(round(max(-oy, 0) * ss)), int(round(max(h - oy, 0) * ss))
        ix0, ix1 = int(round(max(-ox, 0) * ss)), int(round(max(w - ox, 0) * ss))
        inside = cv2.countNonZero(canvas[iy0:iy1, ix0:ix1])
        area = 1.0 / (ss * ss)
    return Silhouette(box, int(round(total * area)), int(round(inside * area)))
