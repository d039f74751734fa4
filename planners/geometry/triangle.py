"""Triangle against closed boxes: the test that a deformation of a path sweeps free space.

A path moved from one polyline to another is homotopic to it (in the free space) when the
triangles swept between them are free; ``triangle_free`` is that test, by the separating-axis
theorem (13 axes: 3 box normals, the triangle's normal and the 9 edge cross products), with
each box grown by the same 1e-9 m rounding guard as the segment test, so round-off can only
call a triangle blocked, never a touching one free.
"""
from __future__ import annotations

import numba
import numpy as np

from planners.geometry.boxtree import tree_box, tree_overlapping

GUARD_M = 1e-9


@numba.njit(cache=True, nogil=True)
def _separates(ax, ay, az, v, hx, hy, hz) -> bool:
    """Axis (ax, ay, az) separates the triangle v (3, 3; box-centred) from the box of half-sizes h."""
    p0 = ax * v[0, 0] + ay * v[0, 1] + az * v[0, 2]
    p1 = ax * v[1, 0] + ay * v[1, 1] + az * v[1, 2]
    p2 = ax * v[2, 0] + ay * v[2, 1] + az * v[2, 2]
    r = hx * abs(ax) + hy * abs(ay) + hz * abs(az)
    return min(p0, p1, p2) > r or max(p0, p1, p2) < -r


@numba.njit(cache=True, nogil=True)
def triangle_hits_box(a, b, c, box) -> bool:
    """Triangle a, b, c (3,) meets the closed box (6,) grown by ``GUARD_M``."""
    v = np.empty((3, 3))
    h = np.empty(3)
    for d in range(3):
        lo, hi = box[d] - GUARD_M, box[d + 3] + GUARD_M
        mid = 0.5 * (lo + hi)
        h[d] = 0.5 * (hi - lo)
        v[0, d], v[1, d], v[2, d] = a[d] - mid, b[d] - mid, c[d] - mid
    for d in range(3):   # the box's normals: bounding boxes apart
        if min(v[0, d], v[1, d], v[2, d]) > h[d] or max(v[0, d], v[1, d], v[2, d]) < -h[d]:
            return False
    e = np.empty((3, 3))
    for k in range(3):
        for d in range(3):
            e[k, d] = v[(k + 1) % 3, d] - v[k, d]
    nx = e[0, 1] * e[1, 2] - e[0, 2] * e[1, 1]
    ny = e[0, 2] * e[1, 0] - e[0, 0] * e[1, 2]
    nz = e[0, 0] * e[1, 1] - e[0, 1] * e[1, 0]
    if _separates(nx, ny, nz, v, h[0], h[1], h[2]):
        return False
    for k in range(3):   # edge x box normal
        ex, ey, ez = e[k, 0], e[k, 1], e[k, 2]
        if (_separates(0.0, -ez, ey, v, h[0], h[1], h[2]) or _separates(ez, 0.0, -ex, v, h[0], h[1], h[2])
                or _separates(-ey, ex, 0.0, v, h[0], h[1], h[2])):
            return False
    return True


@numba.njit(cache=True, nogil=True)
def triangle_free(boundary, tree, a, b, c, rows) -> bool:
    """Triangle a, b, c inside the closed boundary and meeting no closed box of ``tree``;
    ``rows`` is scratch space sized to the tree's rows."""
    lo = np.empty(3)
    hi = np.empty(3)
    for d in range(3):
        lo[d] = min(a[d], b[d], c[d])
        hi[d] = max(a[d], b[d], c[d])
        if lo[d] < boundary[d] or hi[d] > boundary[d + 3]:
            return False
        lo[d] -= GUARD_M
        hi[d] += GUARD_M
    for k in range(tree_overlapping(tree, lo, hi, rows)):
        if triangle_hits_box(a, b, c, tree_box(tree, rows[k])):
            return False
    return True
