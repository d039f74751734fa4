"""The exact primitives every check is built of: a segment against one closed box (slab method).

Boxes are closed sets: touching a face, an edge or a corner counts. The only deviation from
exact real arithmetic is a rounding guard: every box is grown by ``ROUNDING_GUARD_M`` (1e-9 m)
on each side, so floating-point round-off can only ever call a segment that passes within
1e-9 m of a box blocked, never a touching or crossing segment free. Compiled with numba;
scalar arguments, so numba keeps them in registers.
"""
from __future__ import annotations

import math

import numba
import numpy as np

ROUNDING_GUARD_M = 1e-9


def read_only(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a``, for a kernel that only reads it: numba compiles a kernel once
    per argument type, and a writable and a read-only array are two (a map's arrays are read-only)."""
    view = a.view()
    view.flags.writeable = False
    return view


@numba.njit(cache=True, nogil=True, inline="always")
def _clip_slab(a, d, lo, hi, tmin, tmax):
    """Clip the parameter interval [tmin, tmax] of a + t*d to the slab lo <= x <= hi.

    Returns the new interval; an empty one (tmin > tmax) when the segment misses the slab.
    """
    if d == 0.0:
        # parallel to this slab: the segment is inside it everywhere or nowhere
        if a < lo or a > hi:
            return 1.0, 0.0
        return tmin, tmax
    t0 = (lo - a) / d
    t1 = (hi - a) / d
    if t0 > t1:
        t0, t1 = t1, t0
    return max(tmin, t0), min(tmax, t1)


@numba.njit(cache=True, nogil=True, inline="always")
def hits_box(ax, ay, az, bx, by, bz, x0, y0, z0, x1, y1, z1) -> bool:
    """True when the closed segment a-b touches the closed box x0..x1, y0..y1, z0..z1
    grown by the rounding guard. Scalar arguments only: numba keeps them in registers."""
    x0, y0, z0 = x0 - ROUNDING_GUARD_M, y0 - ROUNDING_GUARD_M, z0 - ROUNDING_GUARD_M
    x1, y1, z1 = x1 + ROUNDING_GUARD_M, y1 + ROUNDING_GUARD_M, z1 + ROUNDING_GUARD_M
    # bounding-box rejection first: exact comparisons, and most boxes fail it
    if (max(ax, bx) < x0 or min(ax, bx) > x1 or max(ay, by) < y0 or min(ay, by) > y1
            or max(az, bz) < z0 or min(az, bz) > z1):
        return False
    tmin, tmax = _clip_slab(ax, bx - ax, x0, x1, 0.0, 1.0)
    if tmin > tmax:
        return False
    tmin, tmax = _clip_slab(ay, by - ay, y0, y1, tmin, tmax)
    if tmin > tmax:
        return False
    tmin, tmax = _clip_slab(az, bz - az, z0, z1, tmin, tmax)
    return tmin <= tmax




@numba.njit(cache=True, nogil=True)
def point_distance(p, q) -> float:
    """Euclidean distance between two 3-D points (compiled, for the planners' loops)."""
    return math.sqrt((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2)




@numba.njit(cache=True, nogil=True)
def off_axis_distance(p, base, axis) -> float:
    """Distance (m) from point p to the line through ``base`` along ``axis``."""
    s = 0.0
    for d in range(3):
        if d != axis:
            s += (p[d] - base[d]) ** 2
    return math.sqrt(s)


@numba.njit(cache=True, nogil=True)
def edge_t(a, b, base, axis, fallback) -> float:
    """The coordinate along ``axis`` that minimises |p-a| + |p-b| for p on the line through
    ``base`` along ``axis`` (b unfolded into a's half-plane about the line); ``fallback`` when
    a and b both lie on the line."""
    ra, rb = off_axis_distance(a, base, axis), off_axis_distance(b, base, axis)
    if not ra + rb > 0:
        return fallback
    return (a[axis] * rb + b[axis] * ra) / (ra + rb)
