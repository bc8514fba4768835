"""A built turbine's parts as world vertices and convex pieces: the input of silhouettes and ground shadows."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from wtkit.sim.world import unit_shape


@dataclass(frozen=True)
class TurbineGeometry:
    """One turbine's parts in world space, for silhouettes and ground shadows.

    Attributes:
        vertices: (N, 3) world vertices of all parts (m), part after part.
        pieces: per part name, (P, 2) ``[start, stop)`` ranges of ``vertices`` whose convex hulls
            cover the part (pieces are consecutive mesh rings, hence contiguous).
        coarse_pieces: fewer, looser index groups of all parts (ground shadows).
    """

    vertices: np.ndarray
    pieces: dict[str, np.ndarray]
    coarse_pieces: tuple[np.ndarray, ...]

    @property
    def labelled(self) -> tuple[str, ...]:
        """The parts that belong to a labelled object (all but the nacelle), in a fixed order."""
        return tuple(n for n in ("hub", "blade0", "blade1", "blade2", "tower", "tp") if n in self.pieces)

    @functools.cached_property
    def labelled_pieces(self) -> tuple[np.ndarray, np.ndarray]:
        """``(ranges (P, 2), owner (P,))``: the pieces of :attr:`labelled` parts and their part index."""
        names = self.labelled
        ranges = np.concatenate([self.pieces[n] for n in names])
        owner = np.repeat(np.arange(len(names)), [len(self.pieces[n]) for n in names])
        return ranges, owner

    @classmethod
    def of(cls, parts: list[tuple[str, object]]) -> TurbineGeometry:
        verts, pieces, coarse, offset = [], {}, [], 0
        for name, part in parts:
            v = part.world_vertices()
            verts.append(v)
            fine, loose = piece_ranges(part.shape.key, part.shape.lod)
            pieces[name] = fine + offset
            coarse.append(loose + offset)
            offset += len(v)
        loose_all = np.concatenate(coarse)
        return cls(np.concatenate(verts), pieces, tuple(np.arange(a, b) for a, b in loose_all.tolist()))


@functools.cache
def piece_ranges(key: tuple, lod: int) -> tuple[np.ndarray, np.ndarray]:
    """``[start, stop)`` vertex ranges (P, 2) of a unit shape's fine and coarse convex pieces."""
    shape = unit_shape(key, lod)

    def ranges(pieces: tuple[np.ndarray, ...]) -> np.ndarray:
        out = np.array([(int(idx[0]), int(idx[-1]) + 1) for idx in pieces], np.int64).reshape(-1, 2)
        out.setflags(write=False)
        return out

    return ranges(shape.pieces), ranges(shape.coarse_pieces)
