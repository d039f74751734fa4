"""Exact segment/box collision checks (slab method) for a point robot.

Boxes and the boundary are closed sets: touching a face, an edge or a corner is a collision,
and a point on the boundary is inside the workspace. The only deviation from exact real
arithmetic is a rounding guard: every box is grown by ``ROUNDING_GUARD_M`` (1e-9 m) on each
side, so floating-point round-off can only ever call a segment that passes within 1e-9 m of a
box blocked, never a touching or crossing segment free.

The kernel is compiled with numba; one loop over segments and boxes needs no temporaries, so
memory stays O(M) however many segments and boxes are checked.
"""
from __future__ import annotations

import math

import numba
import numpy as np

ROUNDING_GUARD_M = 1e-9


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
def _hits(ax, ay, az, bx, by, bz, x0, y0, z0, x1, y1, z1) -> bool:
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
def segment_hits_box(ax, ay, az, bx, by, bz, box) -> bool:
    """True when the closed segment a-b touches the closed box ``box`` (xmin..zmax)."""
    return _hits(ax, ay, az, bx, by, bz, box[0], box[1], box[2], box[3], box[4], box[5])


@numba.njit(cache=True, nogil=True)
def segment_free_kernel(boundary, boxes, ax, ay, az, bx, by, bz) -> bool:
    """Both ends inside the closed boundary and no closed box touched."""
    if not (boundary[0] <= ax <= boundary[3] and boundary[1] <= ay <= boundary[4]
            and boundary[2] <= az <= boundary[5]):
        return False
    if not (boundary[0] <= bx <= boundary[3] and boundary[1] <= by <= boundary[4]
            and boundary[2] <= bz <= boundary[5]):
        return False
    for i in range(boxes.shape[0]):
        if _hits(ax, ay, az, bx, by, bz, boxes[i, 0], boxes[i, 1], boxes[i, 2],
                 boxes[i, 3], boxes[i, 4], boxes[i, 5]):
            return False
    return True


@numba.njit(cache=True, nogil=True)
def _segments_free_loop(boundary, boxes, p0, p1, out):
    for m in range(p0.shape[0]):
        out[m] = segment_free_kernel(boundary, boxes, p0[m, 0], p0[m, 1], p0[m, 2],
                                     p1[m, 0], p1[m, 1], p1[m, 2])


def _as_points(p, name: str) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(p, dtype=np.float64))
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (M, 3), got {np.shape(p)}")
    return arr


def _geometry(world) -> tuple[np.ndarray, np.ndarray]:
    boundary = np.ascontiguousarray(world.boundary, dtype=np.float64)
    boxes = np.ascontiguousarray(np.asarray(world.blocks, dtype=np.float64).reshape(-1, 6))
    return boundary, boxes


def checker_arrays(checker) -> tuple[np.ndarray, np.ndarray]:
    """A checker's ``boundary`` (6,) and ``boxes`` (N, 6) as the contiguous float arrays the
    compiled loops test exactly."""
    return (np.ascontiguousarray(checker.boundary, dtype=np.float64),
            np.ascontiguousarray(checker.boxes, dtype=np.float64).reshape(-1, 6))


@numba.njit(cache=True, nogil=True)
def point_distance(p, q) -> float:
    """Euclidean distance between two 3-D points (compiled, for the planners' loops)."""
    return math.sqrt((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2)


def segments_free_arrays(boundary: np.ndarray, boxes: np.ndarray, p0, p1) -> np.ndarray:
    """``segments_free`` on raw arrays: boundary (6,), boxes (N, 6), p0/p1 (M, 3) -> (M,) bool."""
    a, b = _as_points(p0, "p0"), _as_points(p1, "p1")
    if a.shape != b.shape:
        raise ValueError(f"p0 and p1 must have the same shape, got {a.shape} and {b.shape}")
    out = np.empty(a.shape[0], dtype=np.bool_)
    if a.shape[0]:
        _segments_free_loop(np.ascontiguousarray(boundary, dtype=np.float64),
                            np.ascontiguousarray(boxes, dtype=np.float64).reshape(-1, 6), a, b, out)
    return out


def segments_free(world, p0, p1) -> np.ndarray:
    """Exact test of M segments p0[i]-p1[i] (each (M, 3), metres) against a map.

    ``world`` is a ``maps.Map`` (anything with ``boundary`` (6,) and ``blocks`` (N, 6)).
    Returns (M,) bool: True where both ends are inside the boundary and no closed box is touched.
    """
    boundary, boxes = _geometry(world)
    return segments_free_arrays(boundary, boxes, p0, p1)


def segment_free(world, a, b) -> bool:
    """Single-segment fast path of ``segments_free``."""
    boundary, boxes = _geometry(world)
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    return bool(segment_free_kernel(boundary, boxes, a[0], a[1], a[2], b[0], b[1], b[2]))


def points_free(world, points) -> np.ndarray:
    """(M, 3) points -> (M,) bool: inside the closed boundary and in no closed box."""
    pts = _as_points(points, "points")
    return segments_free(world, pts, pts)


def distance_to_boxes(points, boxes: np.ndarray) -> np.ndarray:
    """Euclidean distance (metres) from each of (M, 3) points to the nearest of (N, 6) boxes.

    0 inside or on a box; ``inf`` when there are no boxes.
    """
    pts = _as_points(points, "points")
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    out = np.full(len(pts), np.inf)
    if not len(boxes):
        return out
    chunk = max(1, 2_000_000 // len(boxes))
    for s in range(0, len(pts), chunk):
        p = pts[s:s + chunk, None, :]
        gap = np.maximum(np.maximum(boxes[None, :, :3] - p, p - boxes[None, :, 3:]), 0.0)
        out[s:s + chunk] = np.sqrt((gap ** 2).sum(axis=2)).min(axis=1)
    return out


class BoxChecker:
    """The collision check a planner is given: boxes inflated by ``clearance`` metres.

    Counts every segment it checks in ``checks``. Tests may pass any object with the same
    ``segments_free`` / ``segment_free`` / ``boundary`` / ``boxes`` members.
    """

    def __init__(self, world, clearance: float = 0.0):
        if not np.isfinite(clearance) or clearance < 0:
            raise ValueError(f"clearance must be a finite number >= 0 m, got {clearance}")
        boundary, boxes = _geometry(world)
        self.clearance = float(clearance)
        self.boundary = boundary
        self.boxes = np.ascontiguousarray(
            np.hstack([boxes[:, :3] - clearance, boxes[:, 3:] + clearance]) if len(boxes) else boxes)
        self.checks = 0

    def segments_free(self, p0, p1) -> np.ndarray:
        out = segments_free_arrays(self.boundary, self.boxes, p0, p1)
        self.checks += len(out)
        return out

    def segment_free(self, a, b) -> bool:
        self.checks += 1
        return bool(segment_free_kernel(self.boundary, self.boxes, a[0], a[1], a[2], b[0], b[1], b[2]))

    def point_free(self, p) -> bool:
        return self.segment_free(p, p)
