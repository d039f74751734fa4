"""The visible surface of a map's boxes as one list of quads, for rendering and plots.

A face shared exactly by two boxes (one's +x face on the other's -x face, same rectangle) is
inside the union and dropped; then faces in one plane, of one colour and facing one way, that
continue each other are merged into larger rectangles (first along one axis, then along the
other). A map whose blocks were split k x k x k draws the same quads as the original.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_OTHER = np.array([[1, 2], [0, 2], [0, 1]])   # the two in-plane axes (u, v) of a face normal to each axis


@dataclass(frozen=True)
class Surface:
    """``quads`` (F, 4, 3) corners in metres (counter-clockwise seen from outside), ``normals``
    (F, 3) unit outward normals, ``colors`` (F, 3) 0-255."""

    quads: np.ndarray
    normals: np.ndarray
    colors: np.ndarray

    def __len__(self) -> int:
        return len(self.quads)


def _faces(blocks: np.ndarray, colors: np.ndarray) -> np.ndarray:
    """Rows (axis, side, plane, u0, v0, u1, v1, r, g, b) for the six faces of every box."""
    rows = []
    for axis in range(3):
        u, v = _OTHER[axis]
        for side in (0, 1):
            rows.append(np.column_stack([np.full(len(blocks), axis), np.full(len(blocks), side),
                                         blocks[:, axis + 3 * side], blocks[:, u], blocks[:, v],
                                         blocks[:, u + 3], blocks[:, v + 3], colors]))
    return np.vstack(rows) if rows else np.zeros((0, 10))


def _drop_shared(f: np.ndarray) -> np.ndarray:
    """Remove faces whose rectangle also appears, facing the other way, in the same plane."""
    if not len(f):
        return f
    key = f[:, [0, 2, 3, 4, 5, 6]]
    order = np.lexsort(key.T[::-1])
    k = key[order]
    same_next = np.all(k[1:] == k[:-1], axis=1)
    group = np.concatenate([[0], np.cumsum(~same_next)])
    sides = f[order, 1]
    has_lo = np.bincount(group, weights=(sides == 0)) > 0
    has_hi = np.bincount(group, weights=(sides == 1)) > 0
    keep = ~(has_lo & has_hi)[group]
    return f[order[keep]]


def _merge(f: np.ndarray, lo: int, hi: int, rest: list[int]) -> np.ndarray:
    """Merge faces that continue each other along one in-plane axis (columns lo, hi) and agree
    on the columns ``rest`` (plane, side, colour, the other axis's extent)."""
    if len(f) < 2:
        return f
    order = np.lexsort(np.vstack([f[:, lo], f[:, rest].T[::-1]]))
    g = f[order]
    same = np.all(g[1:, rest] == g[:-1, rest], axis=1) & (g[1:, lo] == g[:-1, hi])
    first = np.flatnonzero(np.concatenate([[True], ~same]))
    last = np.concatenate([first[1:] - 1, [len(g) - 1]])
    out = g[first].copy()
    out[:, hi] = g[last, hi]
    return out


THIN_REL = 2e-3   # a zero-thickness block is drawn this thick (of the boundary's largest extent)


def drawn_blocks(world_map) -> np.ndarray:
    """The blocks as drawn: one of zero thickness along an axis (it blocks planning all the same)
    gets a visible thickness there, so it is not drawn as faces of zero area."""
    blocks = np.array(world_map.blocks, dtype=float).reshape(-1, 6)
    b = np.asarray(world_map.boundary, dtype=float)
    half = 0.5 * THIN_REL * max(float(np.max(b[3:] - b[:3])), 1e-9)
    flat = blocks[:, 3:] <= blocks[:, :3]
    if flat.any():
        lo, hi = blocks[:, :3], blocks[:, 3:]
        lo[flat] -= half
        hi[flat] += half
    return blocks


def surface(world_map) -> Surface:
    """The visible quads of ``world_map``'s blocks (see the module docstring)."""
    blocks = drawn_blocks(world_map)
    colors = np.asarray(world_map.colors, dtype=float).reshape(-1, 3)
    f = _drop_shared(_faces(blocks, colors))
    colour = [7, 8, 9]
    f = _merge(f, 3, 5, [0, 1, 2, 4, 6] + colour)   # along u, rows of equal v extent
    f = _merge(f, 4, 6, [0, 1, 2, 3, 5] + colour)   # along v, columns of equal u extent
    axis = f[:, 0].astype(int)
    side = f[:, 1].astype(int)
    quads = np.empty((len(f), 4, 3))
    uv = [(3, 4), (5, 4), (5, 6), (3, 6)]             # (u0,v0) (u1,v0) (u1,v1) (u0,v1)
    for c, (cu, cv) in enumerate(uv):
        quads[np.arange(len(f)), c, axis] = f[:, 2]
        quads[np.arange(len(f)), c, _OTHER[axis, 0]] = f[:, cu]
        quads[np.arange(len(f)), c, _OTHER[axis, 1]] = f[:, cv]
    # (u, v, n) is right-handed for axis 0 and 2 and left-handed for axis 1; flip to face outward
    flip = (side == 0) != (axis == 1)
    quads[flip] = quads[flip][:, ::-1]
    normals = np.zeros((len(f), 3))
    normals[np.arange(len(f)), axis] = np.where(side == 1, 1.0, -1.0)
    return Surface(quads, normals, f[:, 7:10])
