"""Voxel sets as few axis-aligned boxes: greedy merging, exact both ways.

``greedy_boxes`` covers the occupied voxels of a boolean grid with disjoint boxes: each box
starts at the first uncovered voxel (x-major order), grows along z, then y, then x while every
voxel it would take is occupied and uncovered. The union of the boxes is exactly the voxel set
(``rasterize`` turns boxes back into the grid, for the tests and the importer's self-check).
"""
from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _greedy(occ):
    nx, ny, nz = occ.shape
    used = np.zeros(occ.shape, dtype=np.bool_)
    out = np.empty((16, 6), dtype=np.int64)
    count = 0
    for x in range(nx):
        for y in range(ny):
            for z in range(nz):
                if not occ[x, y, z] or used[x, y, z]:
                    continue
                z1 = z
                while z1 + 1 < nz and occ[x, y, z1 + 1] and not used[x, y, z1 + 1]:
                    z1 += 1
                y1 = y
                while y1 + 1 < ny:
                    ok = True
                    for c in range(z, z1 + 1):
                        if not occ[x, y1 + 1, c] or used[x, y1 + 1, c]:
                            ok = False
                            break
                    if not ok:
                        break
                    y1 += 1
                x1 = x
                while x1 + 1 < nx:
                    ok = True
                    for b in range(y, y1 + 1):
                        for c in range(z, z1 + 1):
                            if not occ[x1 + 1, b, c] or used[x1 + 1, b, c]:
                                ok = False
                                break
                        if not ok:
                            break
                    if not ok:
                        break
                    x1 += 1
                used[x:x1 + 1, y:y1 + 1, z:z1 + 1] = True
                if count == out.shape[0]:
                    bigger = np.empty((2 * out.shape[0], 6), dtype=np.int64)
                    bigger[:count] = out
                    out = bigger
                out[count, 0], out[count, 1], out[count, 2] = x, y, z
                out[count, 3], out[count, 4], out[count, 5] = x1 + 1, y1 + 1, z1 + 1
                count += 1
    return out[:count]


def greedy_boxes(occupied: np.ndarray) -> np.ndarray:
    """Disjoint boxes (M, 6) of voxel indices [x0, y0, z0, x1, y1, z1) (upper ends exclusive)
    whose union is exactly the True voxels of the 3-D boolean array ``occupied``."""
    occ = np.ascontiguousarray(occupied, dtype=np.bool_)
    if occ.ndim != 3:
        raise ValueError(f"need a 3-D voxel grid, got shape {occ.shape}")
    return _greedy(occ)


def owners(boxes: np.ndarray, shape: tuple) -> np.ndarray:
    """The int64 grid of ``shape`` holding, per voxel, the index of the box [x0, y0, z0, x1, y1, z1)
    that covers it (-1 for none); raises ValueError when boxes overlap."""
    grid = np.full(shape, -1, dtype=np.int64)
    for n, (x0, y0, z0, x1, y1, z1) in enumerate(np.asarray(boxes, dtype=np.int64)):
        cell = grid[x0:x1, y0:y1, z0:z1]
        if (cell >= 0).any():
            raise ValueError("boxes overlap")
        cell[...] = n
    return grid


def rasterize(boxes: np.ndarray, shape: tuple) -> np.ndarray:
    """The boolean grid of ``shape`` covered by index boxes [x0, y0, z0, x1, y1, z1)."""
    return owners(boxes, shape) >= 0


def to_metres(boxes: np.ndarray, origin, pitch: float) -> np.ndarray:
    """Index boxes to metric boxes (M, 6): voxel (i, j, k) spans origin + [i, i+1) * pitch."""
    b = np.asarray(boxes, dtype=float)
    o = np.asarray(origin, dtype=float)
    return np.hstack([o + b[:, :3] * pitch, o + b[:, 3:] * pitch])
