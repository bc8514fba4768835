"""Procedural wind-turbine geometry: reference dimensions, blade planform and triangle meshes.

Pure numpy; nothing here touches pybullet. Part meshes are built in a part-local frame:

- tower: z up from the tower base, axis through the local origin.
- nacelle: x along the rotor axis (upwind, horizontal), z up, origin on the yaw axis at the
  tower top.
- hub (spinner): x along the rotor axis (upwind), origin at the rotor apex.
- blade: x = direction of motion (leading edge at zero twist), y = downwind normal of the
  (coned) rotor plane, z = along the span from the root (right-handed); origin at the blade
  root centre.

Lengths are metres, angles degrees unless a name says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Span stations of the normalised planform tables (fraction of blade length from the root).
PLANFORM_S = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0])


@dataclass(frozen=True)
class ReferenceTurbine:
    """Dimensions of a published reference turbine (see docs/scene.md for sources)."""

    name: str
    rotor_radius_m: float
    hub_radius_m: float
    hub_height_m: float
    tower_base_radius_m: float
    tower_top_radius_m: float
    overhang_m: float
    nacelle_lwh_m: tuple[float, float, float]
    chord: tuple[float, ...]  # chord / blade length at PLANFORM_S
    chord_max: tuple[float, float]  # (span fraction, chord / blade length) of the max-chord shoulder
    twist_deg: tuple[float, float]  # root, tip
    prebend_m: float


REFERENCES: dict[str, ReferenceTurbine] = {
    "nrel5mw": ReferenceTurbine(
        "nrel5mw",
        63.0,
        1.5,
        90.0,
        3.0,
        1.935,
        5.02,
        (14.0, 4.6, 4.4),
        (0.0576, 0.0665, 0.0749, 0.0725, 0.0671, 0.0609, 0.0549, 0.0489, 0.0429, 0.0367, 0.0299, 0.0231),
        (0.233, 0.0756),
        (13.31, 0.11),
        0.0,
    ),
    "iea3.4mw": ReferenceTurbine(
        "iea3.4mw",
        65.0,
        2.0,
        110.0,
        2.995,
        1.5,
        5.0,
        (12.5, 4.2, 4.2),
        (0.0413, 0.0540, 0.0663, 0.0675, 0.0603, 0.0492, 0.0398, 0.0335, 0.0302, 0.0262, 0.0183, 0.0032),
        (0.260, 0.0682),
        (20.0, -4.6),
        2.5,
    ),
    "iea15mw": ReferenceTurbine(
        "iea15mw",
        120.0,
        3.0,
        150.0,
        5.0,
        3.25,
        11.075,
        (20.0, 8.5, 8.5),
        (0.0444, 0.0465, 0.0492, 0.0459, 0.0402, 0.0355, 0.0314, 0.0275, 0.0237, 0.0194, 0.0170, 0.0043),
        (0.207, 0.0493),
        (15.6, -1.24),
        4.0,
    ),
}


def chord_table(name: str) -> tuple[np.ndarray, np.ndarray]:
    """Span stations and normalised chords of a reference with its max-chord shoulder inserted."""
    ref = REFERENCES[name]
    s = np.append(PLANFORM_S, ref.chord_max[0])
    c = np.append(np.array(ref.chord), ref.chord_max[1])
    order = np.argsort(s)
    return s[order], c[order]


def blended_chord_table(
    name: str, other: str | None = None, weight: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Chord table of reference ``name`` blended with ``other`` by ``weight`` (0 = pure ``name``).

    Stations are the common planform stations plus every reference's max-chord location.
    """
    s = np.unique(np.concatenate([PLANFORM_S, [r.chord_max[0] for r in REFERENCES.values()]]))
    c = np.interp(s, *chord_table(name))
    if other is not None and weight > 0:
        c = (1 - weight) * c + weight * np.interp(s, *chord_table(other))
    return s, c


def planform(
    s: np.ndarray | float, table: tuple[np.ndarray, np.ndarray], tip_round: float = 0.03
) -> np.ndarray:
    """Chord / blade length at span fractions ``s`` (0 = root, 1 = tip), tip rounded over ``tip_round``.

    Args:
        s: span fractions in [0, 1], any shape.
        table: ``(stations, chords)`` as returned by :func:`chord_table` (or a blend of two).
        tip_round: span fraction over which the tip chord is rounded off (elliptic) to 15 %.
    """
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    c = np.interp(s, table[0], table[1])
    if tip_round > 0:
        u = np.clip((s - (1.0 - tip_round)) / tip_round, 0.0, 1.0)
        c = c * (0.15 + 0.85 * np.sqrt(1.0 - u**2))
    return c


def thickness_ratio(s: np.ndarray) -> np.ndarray:
    """Thickness-to-chord ratio along the span: 1 at the cylindrical root, ~0.18 outboard."""
    return np.interp(
        s, [0.0, 0.04, 0.12, 0.2, 0.3, 0.5, 0.7, 1.0], [1.0, 1.0, 0.7, 0.45, 0.33, 0.25, 0.21, 0.18]
    )


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh in a part-local frame.

    Attributes:
        vertices: (N, 3) float64 metres.
        indices: (M, 3) int32 triangle vertex indices.
        normals: (N, 3) float64 unit vertex normals (outward).
        uvs: (N, 2) float64 texture coordinates.
        ring_size: vertices per ring; the first ``n_rings * ring_size`` vertices are rings
            along the part's axis (used to cut the silhouette into convex pieces).
        n_rings: number of rings.
    """

    vertices: np.ndarray
    indices: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    ring_size: int
    n_rings: int

    def convex_pieces(self, step: int = 1) -> list[np.ndarray]:
        """Vertex-index groups of consecutive rings (``step`` rings apart) whose hulls cover the part."""
        n, k = self.ring_size, self.n_rings
        starts = list(range(0, k - 1, step))
        return [np.arange(a * n, min(a + step, k - 1) * n + n) for a in starts]


def _grid_indices(rows: int, cols: int, wrap: bool) -> np.ndarray:
    """Triangles of a (rows x cols) vertex grid; columns wrap around when ``wrap``."""
    r, c = np.meshgrid(np.arange(rows - 1), np.arange(cols if wrap else cols - 1), indexing="ij")
    a = r * cols + c
    b = r * cols + (c + 1) % cols
    d = (r + 1) * cols + c
    e = (r + 1) * cols + (c + 1) % cols
    tris = np.stack([np.stack([a, b, e], -1), np.stack([a, e, d], -1)], axis=2)
    return tris.reshape(-1, 3).astype(np.int32)


def _normals(vertices: np.ndarray, indices: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals, flipped to point away from ``centres`` (N, 3)."""
    v0, v1, v2 = (vertices[indices[:, k]] for k in range(3))
    fn = np.cross(v1 - v0, v2 - v0)
    n = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(n, indices[:, k], fn)
    out = vertices - centres
    # Flip per face orientation: align accumulated normals with the outward direction.
    flip = np.einsum("ij,ij->i", n, out) < 0
    n[flip] *= -1
    length = np.linalg.norm(n, axis=1, keepdims=True)
    fallback = out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-9)
    return np.where(length > 1e-12, n / np.maximum(length, 1e-12), fallback)


def surface_of_revolution(z: np.ndarray, radius: np.ndarray, n_around: int = 24, axis: str = "z") -> Mesh:
    """A closed-around (open-ended) surface of revolution about the local ``axis`` through the origin.

    Args:
        z: (K,) stations along the axis (m).
        radius: (K,) radius at each station (m); zero radii make a pointed end.
        n_around: vertices per ring.
        axis: ``"z"`` (tower) or ``"x"`` (hub).
    """
    ang = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    zz, aa = np.meshgrid(z, ang, indexing="ij")
    rr = np.repeat(radius[:, None], n_around, axis=1)
    a, b = rr * np.cos(aa), rr * np.sin(aa)
    if axis == "z":
        verts = np.stack([a, b, zz], -1).reshape(-1, 3)
        centres = np.stack([np.zeros_like(zz), np.zeros_like(zz), zz], -1).reshape(-1, 3)
    else:
        verts = np.stack([zz, a, b], -1).reshape(-1, 3)
        centres = np.stack([zz, np.zeros_like(zz), np.zeros_like(zz)], -1).reshape(-1, 3)
    idx = _grid_indices(len(z), n_around, wrap=True)
    uvs = np.stack([aa / (2 * np.pi), (zz - z[0]) / max(z[-1] - z[0], 1e-9)], -1).reshape(-1, 2)
    normals = _normals(verts, idx, centres)
    return Mesh(verts, idx, normals, uvs, n_around, len(z))


def tower_mesh(height_m: float, base_radius_m: float, top_radius_m: float, n_around: int = 28) -> Mesh:
    """Tapered tubular tower from z=0 to ``height_m``."""
    z = np.linspace(0.0, height_m, 5)
    r = np.interp(z, [0.0, height_m], [base_radius_m, top_radius_m])
    return surface_of_revolution(z, r, n_around, axis="z")


def transition_piece_mesh(z0: float, z1: float, radius_m: float, platform_radius_m: float) -> Mesh:
    """Cylindrical transition piece (``z0`` to ``z1``) with an annular platform at the top."""
    z = np.array([z0, z1 - 1.0, z1, z1, z1 + 0.05])
    r = np.array([radius_m, radius_m, radius_m, platform_radius_m, platform_radius_m * 0.98])
    return surface_of_revolution(z, r, 28, axis="z")


def spinner_mesh(radius_m: float, front_m: float, rear_m: float, n_around: int = 20) -> Mesh:
    """Hub spinner: cylinder behind the apex, elliptic nose in front (axis = local +x, upwind)."""
    t = np.linspace(0.0, 1.0, 7)
    x_nose = t * front_m
    r_nose = radius_m * np.sqrt(np.clip(1.0 - t**2, 0.0, 1.0))
    x = np.concatenate([[-rear_m, -rear_m * 0.5], x_nose])
    r = np.concatenate([[radius_m * 0.92, radius_m], r_nose])
    return surface_of_revolution(x, r, n_around, axis="x")


def nacelle_mesh(
    length_m: float, width_m: float, height_m: float, front_x_m: float, n_around: int = 24
) -> Mesh:
    """Rounded-box nacelle (superellipse section) along local x; front face at ``front_x_m``.

    The origin is on the yaw axis at the tower top; the nacelle sits on it (z from 0 to height).
    """
    ang = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    p = 2.0 / 5.0  # superellipse exponent 5: boxy with rounded edges
    cy = np.sign(np.cos(ang)) * np.abs(np.cos(ang)) ** p * width_m / 2
    cz = np.sign(np.sin(ang)) * np.abs(np.sin(ang)) ** p * height_m / 2 + height_m / 2
    x = front_x_m - np.array([0.0, 0.02, 0.1, 0.9, 0.98, 1.0]) * length_m
    shrink = np.array([0.0, 0.86, 1.0, 1.0, 0.9, 0.0])  # closed, slightly rounded ends
    rows = []
    for xi, s in zip(x, shrink, strict=True):
        rows.append(np.stack([np.full(n_around, xi), cy * s, (cz - height_m / 2) * s + height_m / 2], -1))
    verts = np.concatenate(rows)
    centres = np.tile(np.array([[front_x_m - length_m / 2, 0.0, height_m / 2]]), (len(verts), 1))
    centres[:, 0] = np.clip(verts[:, 0], front_x_m - 0.9 * length_m, front_x_m - 0.1 * length_m)
    idx = _grid_indices(len(x), n_around, wrap=True)
    uvs = np.stack([np.tile(ang / (2 * np.pi), len(x)), np.repeat(np.linspace(0, 1, len(x)), n_around)], -1)
    return Mesh(verts, idx, _normals(verts, idx, centres), uvs, n_around, len(x))


@dataclass(frozen=True)
class BladeShape:
    """Blade sections in the blade frame (see module doc).

    Attributes:
        mesh: the blade surface.
        leading_edge: (K, 3) leading-edge points from root to tip (m, blade frame).
        span: (K,) span stations (m from the root).
    """

    mesh: Mesh
    leading_edge: np.ndarray
    span: np.ndarray


def blade_mesh(
    length_m: float,
    table: tuple[np.ndarray, np.ndarray],
    twist_deg: tuple[float, float],
    pitch_deg: float,
    prebend_m: float = 0.0,
    n_span: int = 26,
    n_around: int = 18,
) -> BladeShape:
    """Blade with a cylindrical root blending into a cambered airfoil, twisted and pitched.

    Args:
        length_m: blade length (root to tip).
        table: normalised chord table (:func:`chord_table`).
        twist_deg: (root, tip) twist; it falls like (1 - s)^1.5 towards the tip.
        pitch_deg: pitch added to the twist (positive rotates the leading edge upwind).
        prebend_m: tip deflection upwind (quadratic along the span).

    Sections are built with y upwind, then mirrored into the right-handed blade frame (y downwind).
        n_span: sections along the span (clustered at root and tip).
        n_around: points per section.
    """
    u = np.linspace(0.0, 1.0, n_span)
    s = 0.5 - 0.5 * np.cos(np.pi * u)  # cluster stations at root and tip
    s = 0.5 * (s + u)
    chord = planform(s, table) * length_m
    tc = thickness_ratio(s)
    w = np.clip((s - 0.03) / 0.2, 0.0, 1.0)
    w = w * w * (3 - 2 * w)  # smoothstep: circle -> airfoil
    twist = twist_deg[1] + (twist_deg[0] - twist_deg[1]) * (1.0 - s) ** 1.5
    phi = np.radians(twist + pitch_deg)

    th = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    xc = 0.5 * (1.0 + np.cos(th))  # 0 = leading edge (th = pi), 1 = trailing edge (th = 0)
    upper = th < np.pi
    # NACA-like thickness (unit t/c) and a small camber line.
    yt = 5.0 * (0.2969 * np.sqrt(xc) - 0.1260 * xc - 0.3516 * xc**2 + 0.2843 * xc**3 - 0.1036 * xc**4)
    yc = np.where(xc < 0.4, 0.04 / 0.16 * (0.8 * xc - xc**2), 0.04 / 0.36 * (0.2 + 0.8 * xc - xc**2))
    sections = []
    le = []
    for k in range(n_span):
        y_air = yc + np.where(upper, 1.0, -1.0) * yt * tc[k]
        y_cir = 0.5 * np.sin(th)
        y = w[k] * y_air + (1 - w[k]) * y_cir
        pitch_axis = 0.5 - 0.2 * w[k]
        cx = (pitch_axis - xc) * chord[k]  # + towards the leading edge
        cy = -y * chord[k]  # suction side (upper) faces downwind (-y)
        c, sn = np.cos(phi[k]), np.sin(phi[k])
        bx = c * cx - sn * cy
        by = -(sn * cx + c * cy + prebend_m * s[k] ** 2)  # frame y points downwind
        sections.append(np.stack([bx, by, np.full(n_around, s[k] * length_m)], -1))
        le_local = pitch_axis * chord[k]
        le.append([c * le_local, -(sn * le_local + prebend_m * s[k] ** 2), s[k] * length_m])
    verts = np.concatenate(sections)
    centres = np.concatenate([np.tile(sec.mean(axis=0), (n_around, 1)) for sec in sections])
    idx = _grid_indices(n_span, n_around, wrap=True)
    # close the tip with a fan around the last section's centre
    tip_c = len(verts)
    verts = np.vstack([verts, sections[-1].mean(axis=0) + [0.0, 0.0, 0.02 * chord[-1]]])
    centres = np.vstack([centres, sections[-1].mean(axis=0) - [0.0, 0.0, 1.0]])
    last = (n_span - 1) * n_around
    fan = np.array([[last + j, last + (j + 1) % n_around, tip_c] for j in range(n_around)], dtype=np.int32)
    idx = np.vstack([idx, fan])
    uvs = np.vstack([np.stack([np.tile(th / (2 * np.pi), n_span), np.repeat(s, n_around)], -1), [[0.5, 1.0]]])
    mesh = Mesh(verts, idx, _normals(verts, idx, centres), uvs, n_around, n_span)
    return BladeShape(mesh, np.asarray(le), s * length_m)


def blade_collision_boxes(shape: BladeShape, n_boxes: int = 5) -> list[tuple[np.ndarray, np.ndarray]]:
    """Approximate a blade by ``n_boxes`` axis-aligned (blade frame) boxes: ``[(centre, half_extents)]``."""
    v = shape.mesh.vertices
    z = v[:, 2]
    edges = np.linspace(0.0, z.max(), n_boxes + 1)
    boxes = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        sel = v[(z >= a - 1e-6) & (z <= b + 1e-6)]
        lo, hi = sel.min(axis=0), sel.max(axis=0)
        boxes.append(((lo + hi) / 2, np.maximum((hi - lo) / 2, 0.05)))
    return boxes
