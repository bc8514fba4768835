"""World construction: turbine parts as scaled unit shapes, posed in world coordinates.

Each turbine is six or seven static pybullet bodies (tower, transition piece offshore,
nacelle, hub, three blades) with visual meshes and primitive collision shapes. Part ids in
``Frame.seg`` are ``turbine_index * PARTS_PER_TURBINE + PART_*``.

Every part is a *unit shape* from a small, finite library (one blade per planform blend, one
tower per taper ratio, one nacelle, one spinner, one transition piece) scaled by
``meshScale`` and posed by the body transform; blade pitch is a rotation of the blade body.
pybullet keeps about 150 kB per newly parsed vertex list for the life of the process
(``resetSimulation`` does not return it), so the library's Python lists are built once per
process and passed again on every build: the world can be rebuilt for every image without
memory growth.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from wtkit.sim.params import TurbineParams, hub_position
from wtkit.sim.turbine import (
    REFERENCES,
    BladeShape,
    Mesh,
    blade_collision_boxes,
    blade_mesh,
    blended_chord_table,
    nacelle_mesh,
    spinner_mesh,
    tower_mesh,
    transition_piece_mesh,
)

PARTS_PER_TURBINE = 8
PART_TOWER, PART_NACELLE, PART_HUB, PART_BLADE0, PART_TP = 0, 1, 2, 3, 6
RAL_1023 = (247 / 255, 181 / 255, 0.0)


@dataclass(frozen=True)
class BladeInfo:
    """World-space blade geometry (m).

    Attributes:
        root_xyz: (3,) blade root centre.
        tip_xyz: (3,) blade tip.
        leading_edge: (K, 3) leading-edge polyline from root to tip.
    """

    root_xyz: np.ndarray
    tip_xyz: np.ndarray
    leading_edge: np.ndarray


@dataclass
class TurbineInfo:
    """A built turbine in world coordinates (m). Index 0 in ``Simulator.turbines`` is the main one.

    Attributes:
        base_xyz: tower base (on the ground / sea level).
        hub_xyz: rotor apex.
        rotor_axis: unit vector along the shaft pointing upwind (the side the rotor faces).
        rotor_radius_m, hub_height_m, tower_top_radius_m, tower_base_radius_m: dimensions.
        tower_base_z_m: z of the tubular tower's foot (the transition piece top offshore, else 0).
        body_ids: pybullet body id per part name (``tower``, ``nacelle``, ``hub``, ``blade0``..).
        part_ids: ``Frame.seg`` value per part name.
        blades: per blade world geometry.
        params: the sampled parameters this turbine was built from.
    """

    base_xyz: np.ndarray
    hub_xyz: np.ndarray
    rotor_axis: np.ndarray
    rotor_radius_m: float
    hub_height_m: float
    tower_top_radius_m: float
    tower_base_radius_m: float
    tower_base_z_m: float
    body_ids: dict[str, int]
    part_ids: dict[str, int]
    blades: list[BladeInfo]
    params: TurbineParams


def _rot_z(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _quat(r: np.ndarray) -> list[float]:
    """(x, y, z, w) quaternion of a rotation matrix."""
    m = r
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    return [float(v) for v in q]


def rotor_frame(t: TurbineParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(axis, up, side)``: upwind shaft axis, in-plane 'up' (blade at azimuth 0) and ``up x axis``."""
    yaw, tilt = math.radians(t.yaw_deg), math.radians(t.tilt_deg)
    axis = np.array([math.cos(tilt) * math.cos(yaw), math.cos(tilt) * math.sin(yaw), math.sin(tilt)])
    up = np.array([0.0, 0.0, 1.0]) - axis * axis[2]
    up /= np.linalg.norm(up)
    side = np.cross(up, axis)
    return axis, up, side


def blade_rotation(t: TurbineParams, k: int) -> np.ndarray:
    """(3, 3) blade-frame -> world rotation of blade ``k`` (columns: motion, downwind normal, span)."""
    axis, up, side = rotor_frame(t)
    a = math.radians(t.azimuth_deg + 120.0 * k)
    radial = math.cos(a) * up + math.sin(a) * side
    motion = np.cross(radial, axis)
    b = math.radians(t.precone_deg)
    span = math.cos(b) * radial + math.sin(b) * axis
    normal = -math.sin(b) * radial + math.cos(b) * axis
    return np.stack([motion, -normal, span], axis=1)


@dataclass(frozen=True)
class UnitShape:
    """A unit-size part mesh with its pybullet-ready lists (built once per process).

    Attributes:
        key: library key.
        mesh: the unit mesh (local frame, see :mod:`wtkit.sim.turbine`).
        lists: ``(vertices, indices, normals, uvs)`` Python lists, reused on every build.
        pieces: vertex-index groups whose convex hulls cover the part (silhouettes).
        coarse_pieces: fewer, larger groups (ground shadows, where a looser cover is fine).
        leading_edge: (K, 3) unit-blade leading edge (blades only).
    """

    key: tuple
    lod: int
    mesh: Mesh
    lists: tuple[list, list, list, list]
    pieces: tuple[np.ndarray, ...]
    coarse_pieces: tuple[np.ndarray, ...]
    leading_edge: np.ndarray | None = None


@functools.cache
def unit_shape(key: tuple, lod: int = 0) -> UnitShape:
    """The library shape for ``key`` (finite key set; see module doc).

    Keys: ``("blade", reference, blend_reference, blend_weight)``, ``("tower", taper)``,
    ``("tp",)``, ``("nacelle",)``, ``("hub",)``. ``lod=1`` is a coarse version for small,
    distant turbines (fewer triangles: cheaper to create and to render).
    """
    le = None
    kind = key[0]
    fine = lod == 0
    if kind == "blade":
        ref = REFERENCES[key[1]]
        s, c = blended_chord_table(ref.name, key[2], key[3])
        length = ref.rotor_radius_m - ref.hub_radius_m
        shape = blade_mesh(
            1.0,
            (s, c),
            ref.twist_deg,
            0.0,
            ref.prebend_m / length,
            n_span=22 if fine else 12,
            n_around=16 if fine else 10,
        )
        mesh, le, step = shape.mesh, shape.leading_edge, 2
    elif kind == "tower":
        mesh, step = tower_mesh(1.0, 1.0, key[1], n_around=28 if fine else 12), 1
    elif kind == "tp":
        mesh, step = transition_piece_mesh(0.0, 1.0, 1.0, 1.45), 1
    elif kind == "nacelle":
        mesh, step = nacelle_mesh(1.0, 1.0, 1.0, 0.0, n_around=24 if fine else 12), 2
    elif kind == "hub":
        mesh, step = spinner_mesh(1.0, 1.3, 1.2, n_around=20 if fine else 10), 2
    else:
        raise KeyError(f"unknown unit shape {key!r}")
    for arr in (mesh.vertices, mesh.indices, mesh.normals, mesh.uvs):
        arr.setflags(write=False)
    lists = (
        mesh.vertices.tolist(),
        mesh.indices.reshape(-1).tolist(),
        mesh.normals.tolist(),
        mesh.uvs.tolist(),
    )
    coarse = mesh.convex_pieces(max(1, (mesh.n_rings - 1) // 3) if kind == "blade" else mesh.n_rings)
    return UnitShape(key, lod, mesh, lists, tuple(mesh.convex_pieces(step)), tuple(coarse), le)


@dataclass(frozen=True)
class PartSpec:
    """One body to create: a unit shape, its scale, world pose, paint and collision primitives.

    ``collision`` is ``("sphere", radius)``, ``("cylinders", [(z_centre, radius, height)])`` or
    ``("boxes", [(centre, half_extents)])`` in the body frame (metres).
    """

    name: str
    shape: UnitShape
    scale: tuple[float, float, float]
    rotation: np.ndarray
    translation: np.ndarray
    colour: tuple[float, float, float]
    collision: tuple

    def world_vertices(self) -> np.ndarray:
        """(N, 3) world vertices (m)."""
        return (self.shape.mesh.vertices * self.scale) @ self.rotation.T + self.translation


def _tower_top(t: TurbineParams) -> float:
    h = t.nacelle_lwh_m[2]
    top = t.hub_height_m - 0.5 * h - t.overhang_m * math.tan(math.radians(t.tilt_deg))
    return max(top, t.tp_height_m + 1.0)


def _spinner_radius(t: TurbineParams) -> float:
    return 1.1 * max(t.hub_radius_m, 0.5 * t.chord[0] * (t.rotor_radius_m - t.hub_radius_m) * 1.05)


def _rot_axis_z(rb: np.ndarray, deg: float) -> np.ndarray:
    """``rb`` with the blade pitched by ``deg`` about its span axis (leading edge towards upwind = -y)."""
    return rb @ _rot_z(-deg)


def turbine_parts(t: TurbineParams, lod: int = 0) -> list[PartSpec]:
    """All bodies of one turbine: tower, transition piece (offshore), nacelle, hub, blade0-2.

    Args:
        t: turbine parameters.
        lod: mesh level of detail (0 = full, 1 = coarse for distant turbines).
    """
    base = np.asarray(t.base_xyz, dtype=np.float64)
    col = t.colour
    eye = np.eye(3)
    parts = []
    tower_h = _tower_top(t) - t.tp_height_m
    taper = round(t.tower_top_radius_m / t.tower_base_radius_m, 2)
    rb, rt = t.tower_base_radius_m, t.tower_top_radius_m
    cyl = [((k + 0.5) * tower_h / 3, rb + (rt - rb) * (k + 0.5) / 3, tower_h / 3) for k in range(3)]
    parts.append(
        PartSpec(
            "tower",
            unit_shape(("tower", taper), lod),
            (rb, rb, tower_h),
            eye,
            base + [0.0, 0.0, t.tp_height_m],
            col,
            ("cylinders", cyl),
        )
    )
    if t.tp_height_m > 0:
        r_tp, z0 = rb * 1.12, -4.0
        h_tp = t.tp_height_m - z0
        parts.append(
            PartSpec(
                "tp",
                unit_shape(("tp",), lod),
                (r_tp, r_tp, h_tp),
                eye,
                base + [0.0, 0.0, z0],
                RAL_1023,
                ("cylinders", [(h_tp / 2, r_tp, h_tp)]),
            )
        )
    L, W, H = t.nacelle_lwh_m
    r_spin = _spinner_radius(t)
    front = t.overhang_m - 0.6 * r_spin
    r_yaw = _rot_z(t.yaw_deg)
    nac_box = (np.array([-L / 2, 0.0, H / 2]), np.array([L / 2, W / 2, H / 2]))
    parts.append(
        PartSpec(
            "nacelle",
            unit_shape(("nacelle",), lod),
            (L, W, H),
            r_yaw,
            base + [0.0, 0.0, _tower_top(t)] + r_yaw @ [front, 0.0, 0.0],
            col,
            ("boxes", [nac_box]),
        )
    )
    axis, up, side = rotor_frame(t)
    hub = hub_position(t)
    parts.append(
        PartSpec(
            "hub",
            unit_shape(("hub",), lod),
            (r_spin,) * 3,
            np.stack([axis, side, up], axis=1),
            hub,
            col,
            ("sphere", r_spin),
        )
    )
    length = t.rotor_radius_m - t.hub_radius_m
    bw = round(t.blend_weight, 3)
    blade = unit_shape(("blade", t.reference, t.blend_reference if bw > 0 else None, bw), lod)
    boxes = [(c * length, he * length) for c, he in blade_collision_boxes_unit(blade)]
    for k in range(3):
        r_b = _rot_axis_z(blade_rotation(t, k), t.pitch_deg)
        parts.append(
            PartSpec(
                f"blade{k}",
                blade,
                (length,) * 3,
                r_b,
                hub + r_b[:, 2] * t.hub_radius_m,
                col,
                ("boxes", boxes),
            )
        )
    return parts


@functools.cache
def _unit_boxes(key: tuple) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    shape = unit_shape(key, 1)
    return tuple(blade_collision_boxes(BladeShape(shape.mesh, shape.leading_edge, np.zeros(0))))


def blade_collision_boxes_unit(shape: UnitShape) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """Collision boxes ``(centre, half_extents)`` of a unit blade (multiply by the blade length)."""
    return _unit_boxes(shape.key)


def blade_infos(parts: list[PartSpec]) -> list[BladeInfo]:
    """World root, tip and leading edge of the three blades of one turbine's parts."""
    out = []
    for part in parts:
        if part.name.startswith("blade"):
            le = (part.shape.leading_edge * part.scale) @ part.rotation.T + part.translation
            tip = (part.shape.mesh.vertices[-1] * part.scale) @ part.rotation.T + part.translation
            out.append(BladeInfo(part.translation.copy(), tip, le))
    return out


def _collision_shape(cid: int, spec: tuple) -> int:
    import pybullet as p

    kind = spec[0]
    if kind == "sphere":
        return p.createCollisionShape(p.GEOM_SPHERE, radius=float(spec[1]), physicsClientId=cid)
    if kind == "cylinders":
        items = spec[1]
        return p.createCollisionShapeArray(
            [p.GEOM_CYLINDER] * len(items),
            radii=[float(r) for _, r, _ in items],
            lengths=[float(h) for _, _, h in items],
            collisionFramePositions=[[0.0, 0.0, float(z)] for z, _, _ in items],
            physicsClientId=cid,
        )
    boxes = spec[1]
    return p.createCollisionShapeArray(
        [p.GEOM_BOX] * len(boxes),
        halfExtents=[np.asarray(he, dtype=float).tolist() for _, he in boxes],
        collisionFramePositions=[np.asarray(c, dtype=float).tolist() for c, _ in boxes],
        physicsClientId=cid,
    )


def create_part(cid: int, part: PartSpec, collision: bool = True) -> int:
    """Create the static pybullet body of ``part`` (visual + optional collision shape); returns its id."""
    import pybullet as p

    v, i, n, uv = part.shape.lists
    vis = p.createVisualShape(
        p.GEOM_MESH,
        vertices=v,
        indices=i,
        normals=n,
        uvs=uv,
        meshScale=list(part.scale),
        rgbaColor=[*part.colour, 1.0],
        specularColor=[0.4, 0.4, 0.4],
        physicsClientId=cid,
    )
    col = _collision_shape(cid, part.collision) if collision else -1
    return p.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=col,
        baseVisualShapeIndex=vis,
        basePosition=part.translation.tolist(),
        baseOrientation=_quat(part.rotation),
        physicsClientId=cid,
    )
