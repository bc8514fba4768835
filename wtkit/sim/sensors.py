"""What a drone's sensors and a ground-truth tool read from a built world (the Simulator's sensor API).

- :class:`BodyImage`: the bare render of a camera, no sky, haze, shadows or effects: planar depth
  and pybullet body id per pixel, and optionally the RGB image
  (:meth:`wtkit.sim.Simulator.body_image`);
- :class:`MainTurbine`: the main (inspected) turbine of the built world, frozen
  (:attr:`wtkit.sim.Simulator.main_turbine`);
- :func:`trailing_edges`: a built turbine's blade trailing edges in world coordinates (the
  leading edges are ``BladeInfo.leading_edge``).

Distances between bodies, adding and removing the drone's body and the drone's physics settings
are :class:`~wtkit.sim.Simulator` methods (``closest_distance``, ``add_drone``, ``remove_body``,
``configure_physics``).
"""

from __future__ import annotations

import types
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from wtkit.sim.world import TurbineInfo, turbine_parts

#: The parts of a rotor, in the order of :attr:`MainTurbine.rotor_body_ids`.
ROTOR_PARTS = ("hub", "blade0", "blade1", "blade2")


@dataclass(frozen=True)
class BodyImage:
    """One camera's bare render of the world's bodies.

    Attributes:
        depth: (H, W) float32 planar depth (m) of the bodies; inf where there is none (sky; the
            ground and the sea are painted, not bodies).
        seg: (H, W) int32 pybullet body id per pixel, -1 where there is no body.
        rgb: (H, W, 3) uint8 bare render (no sky, haze, shadows or sensor effects), or None when
            not asked for.
    """

    depth: np.ndarray
    seg: np.ndarray
    rgb: np.ndarray | None = None


def _frozen(a: np.ndarray) -> np.ndarray:
    out = np.array(a, dtype=np.float64)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class MainTurbine:
    """The main turbine of a built world (index 0 of ``Simulator.turbines``), in world metres.

    Attributes:
        hub_xyz: (3,) rotor apex.
        base_xyz: (3,) tower base (on the ground / sea level).
        rotor_axis: (3,) unit vector along the shaft pointing upwind (the side the rotor faces).
        rotor_radius_m: rotor radius.
        pitch_deg: blade pitch (80-90 for a parked, feathered rotor).
        body_ids: pybullet body id per part name (``tower``, ``nacelle``, ``hub``, ``blade0``..).

    The arrays are read-only copies.
    """

    hub_xyz: np.ndarray
    base_xyz: np.ndarray
    rotor_axis: np.ndarray
    rotor_radius_m: float
    pitch_deg: float
    body_ids: Mapping[str, int]

    @classmethod
    def of(cls, info: TurbineInfo) -> MainTurbine:
        """The frozen view of a built turbine."""
        return cls(
            hub_xyz=_frozen(info.hub_xyz),
            base_xyz=_frozen(info.base_xyz),
            rotor_axis=_frozen(info.rotor_axis),
            rotor_radius_m=float(info.rotor_radius_m),
            pitch_deg=float(info.params.pitch_deg),
            body_ids=types.MappingProxyType({name: int(b) for name, b in info.body_ids.items()}),
        )

    @property
    def rotor_body_ids(self) -> tuple[int, ...]:
        """Body ids of the rotor: the hub, then blades 0, 1 and 2 (:data:`ROTOR_PARTS`)."""
        return tuple(self.body_ids[name] for name in ROTOR_PARTS)


def trailing_edges(turbine: TurbineInfo) -> list[np.ndarray]:
    """World trailing-edge polylines (K, 3), root to tip, of a built turbine's blades (blade k at index k).

    The trailing edge is the ring vertex at ``xc = 1`` of every section of the blade mesh
    (:func:`wtkit.sim.turbine.blade_mesh`); the turbine's parts are rebuilt at full detail (the
    main turbine is always built so).
    """
    out = []
    for part in turbine_parts(turbine.params, lod=0):
        if not part.name.startswith("blade"):
            continue
        mesh = part.shape.mesh
        te_local = mesh.vertices[: mesh.n_rings * mesh.ring_size : mesh.ring_size]  # xc = 1: ring vertex 0
        out.append((te_local * part.scale) @ part.rotation.T + part.translation)
    return out
