"""Lengths along polylines (metres), without overflow; the vertices a polyline turns at."""
from __future__ import annotations

import math

import numba
import numpy as np


def norms(v) -> np.ndarray:
    """Euclidean norms of the rows of ``v`` (..., 3) without overflow: a 1e300 m coordinate has a
    1e300 m norm, not infinity (``np.linalg.norm`` squares first)."""
    v = np.asarray(v, dtype=float)
    return np.hypot(np.hypot(v[..., 0], v[..., 1]), v[..., 2])


def path_length(path) -> float:
    """Sum of segment lengths (metres) of a (K, 3) polyline."""
    path = np.asarray(path, dtype=float).reshape(-1, 3)
    return float(norms(np.diff(path, axis=0)).sum()) if len(path) > 1 else 0.0


def points_along(path, count: int) -> tuple[np.ndarray, np.ndarray]:
    """(arc lengths (count,) m, points (count, 3)) evenly spaced along a polyline (K, 3), its
    ends included; a single point is returned as it is."""
    path = np.asarray(path, dtype=float).reshape(-1, 3)
    if len(path) == 1:
        return np.zeros(1), path.copy()
    s = np.concatenate([[0.0], np.cumsum(norms(np.diff(path, axis=0)))])
    q = np.linspace(0.0, s[-1], count)
    return q, np.column_stack([np.interp(q, s, path[:, i]) for i in range(3)])


def turning_vertices(points) -> np.ndarray:
    """Indices of the vertices of a polyline of distinct points (K, 3) that it does not go
    straight on through, first and last included: a vertex is dropped when the segment to it
    from the last vertex kept and the next segment are parallel (cross product within 1e-12 of
    their lengths' product) and point the same way."""
    pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    return _turning_kernel(pts) if len(pts) > 2 else np.arange(len(pts))


@numba.njit(cache=True, nogil=True)
def _turning_kernel(p):
    n = p.shape[0]
    keep = np.empty(n, dtype=np.int64)
    keep[0] = 0
    kept = 1
    for i in range(1, n - 1):
        last = keep[kept - 1]
        d1 = p[i] - p[last]
        d2 = p[i + 1] - p[i]
        cx = d1[1] * d2[2] - d1[2] * d2[1]
        cy = d1[2] * d2[0] - d1[0] * d2[2]
        cz = d1[0] * d2[1] - d1[1] * d2[0]
        n1 = math.sqrt(d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2])
        n2 = math.sqrt(d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2])
        if math.sqrt(cx * cx + cy * cy + cz * cz) <= 1e-12 * n1 * n2 and d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2] > 0:
            continue
        keep[kept] = i
        kept += 1
    keep[kept] = n - 1
    return keep[:kept + 1].copy()
