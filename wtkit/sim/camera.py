"""Pinhole camera: look-at pose, intrinsics, projection and per-pixel rays.

Conventions: world z up, metres. The camera frame is OpenGL's (the one pybullet's
``computeViewMatrix`` uses): x right, y up, the camera looks along -z. Pixel coordinates are
x right, y down, origin at the top-left corner of the top-left pixel (pixel centres at +0.5).
``depth`` means planar z-depth (distance along the optical axis), not ray length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class CameraParams:
    """A look-at pinhole camera.

    Attributes:
        position: camera centre in world coordinates (m).
        target: point the optical axis passes through (m).
        up: approximate up direction (world); roll is encoded by tilting it.
        fov_deg: vertical field of view (degrees).
        width, height: image size (pixels).
        near, far: clip distances (m) for the rendered bodies.
    """

    position: Vec3
    target: Vec3
    up: Vec3 = (0.0, 0.0, 1.0)
    fov_deg: float = 60.0
    width: int = 640
    height: int = 480
    near: float = 0.5
    far: float = 5000.0

    def rotation(self) -> np.ndarray:
        """(3, 3) rows = camera x (right), y (up), z (backwards) axes in world coordinates."""
        r = self.__dict__.get("_rotation")
        if r is None:
            r = self._compute_rotation()
            r.setflags(write=False)
            object.__setattr__(self, "_rotation", r)  # cache on the frozen instance (not a field)
        return r

    def _compute_rotation(self) -> np.ndarray:
        eye = np.asarray(self.position, dtype=np.float64)
        fwd = np.asarray(self.target, dtype=np.float64) - eye
        fwd /= max(np.linalg.norm(fwd), 1e-12)
        right = np.cross(fwd, np.asarray(self.up, dtype=np.float64))
        if np.linalg.norm(right) < 1e-9:  # looking along up: pick any perpendicular
            right = np.cross(fwd, [1.0, 0.0, 0.0] if abs(fwd[0]) < 0.9 else [0.0, 1.0, 0.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, fwd)
        return np.stack([right, up, -fwd])

    def view_matrix(self) -> np.ndarray:
        """(4, 4) world -> camera transform (OpenGL camera frame: x right, y up, looking along -z)."""
        r = self.rotation()
        m = np.eye(4)
        m[:3, :3] = r
        m[:3, 3] = -r @ np.asarray(self.position, dtype=np.float64)
        return m

    def focal_px(self) -> float:
        """Focal length in pixels (square pixels)."""
        return 0.5 * self.height / math.tan(math.radians(self.fov_deg) / 2)

    def intrinsics(self) -> np.ndarray:
        """(3, 3) K for pixels x right, y down: ``[u, v, 1]^T ~ K [X, -Y, -Z]^T`` of camera coordinates."""
        f = self.focal_px()
        return np.array([[f, 0.0, self.width / 2], [0.0, f, self.height / 2], [0.0, 0.0, 1.0]])

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points.

        Args:
            points: (N, 3) world coordinates (m).

        Returns:
            ``(uv, depth)``: (N, 2) pixel coordinates and (N,) planar depth (m, > 0 in front).
        """
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        cam = (pts - np.asarray(self.position)) @ self.rotation().T
        depth = -cam[:, 2]
        f = self.focal_px()
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.width / 2 + f * cam[:, 0] / depth
            v = self.height / 2 - f * cam[:, 1] / depth
        return np.stack([u, v], -1), depth

    def pybullet_view(self) -> list[float]:
        """Column-major 16 floats for ``p.getCameraImage(viewMatrix=...)``."""
        return self.view_matrix().T.reshape(-1).tolist()

    def pybullet_projection(self) -> list[float]:
        """Column-major 16 floats of the OpenGL perspective matrix (vertical FOV, aspect w/h)."""
        f = 1.0 / math.tan(math.radians(self.fov_deg) / 2)
        a = self.width / self.height
        n, fa = self.near, self.far
        m = np.array(
            [
                [f / a, 0.0, 0.0, 0.0],
                [0.0, f, 0.0, 0.0],
                [0.0, 0.0, (fa + n) / (n - fa), 2 * fa * n / (n - fa)],
                [0.0, 0.0, -1.0, 0.0],
            ]
        )
        return m.T.reshape(-1).tolist()

    def ray_components(self, scale: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """World ray directions of pixel centres (not normalised; unit length along the optical axis).

        Args:
            scale: subsampling factor (rays of a (H/scale, W/scale) grid covering the same view).

        Returns:
            ``(dx, dy, dz, forward)``: three (h, w) float32 arrays and the (3,) forward axis. A
            world point ``position + t * (dx, dy, dz)`` has planar depth ``t``.
        """
        w, h = self.width // scale, self.height // scale
        f = self.focal_px() / scale
        xs = ((np.arange(w, dtype=np.float32) + 0.5) - w / 2) / f
        ys = -((np.arange(h, dtype=np.float32) + 0.5) - h / 2) / f
        r = self.rotation().astype(np.float32)
        fwd = -r[2]
        comps = [xs[None, :] * r[0, k] + ys[:, None] * r[1, k] + fwd[k] for k in range(3)]
        return comps[0], comps[1], comps[2], fwd


def linear_depth(zbuf: np.ndarray, near: float, far: float) -> np.ndarray:
    """Planar depth in metres of a pybullet depth buffer (values in [0, 1]) with clip planes ``near``
    and ``far`` (float32 for a float32 buffer)."""
    return far * near / (far - (far - near) * np.asarray(zbuf))


def sphere_in_view(cam: CameraParams, centre: np.ndarray, radius: float) -> bool:
    """False when a sphere (world centre, radius in m) lies fully outside the view frustum (conservative)."""
    rel = np.asarray(centre, dtype=np.float64) - np.asarray(cam.position)
    x, y, z = cam.rotation() @ rel
    depth = -z
    if depth < -radius:
        return False
    ty = math.tan(math.radians(cam.fov_deg) / 2)
    tx = ty * cam.width / cam.height
    # distance from the sphere centre to each side plane of the frustum
    return all((abs(c) - t * depth) / math.sqrt(1 + t * t) <= radius for t, c in ((tx, x), (ty, y)))
