"""Free axis-aligned boxes: exact tests against the map's boxes, and boxes grown face by face
into the free space around a seed: the corridor of a blended motion (``sim.motion.blend``).

A box is grown from a seed face by face (as Safe Flight Corridor and Btraj do), each face
moving out by at most ``step_m`` per round, until every face is blocked by a box of the
checker (the map's boxes inflated by the clearance), by the boundary, or by the size cap.
The result is proved free by an exact closed-box overlap test.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from planners.geometry.boxtree import BoxTree, boxes_overlapping, tree_meets

GAP_M = 1e-9   # a grown face stops this short of a blocking box: the box stays disjoint from it


@dataclass(frozen=True)
class CorridorParams:
    """``reach_m``: how far a face may move from the seed; ``step_m``: growth per round (small
    steps keep the box balanced instead of one face taking all the room)."""

    reach_m: float = 2.0
    step_m: float = 0.25


def grow_box(tree: BoxTree, boundary: np.ndarray, seed,
             params: CorridorParams = CorridorParams()) -> np.ndarray | None:
    """The free box (6,) grown from ``seed`` (metres: a point (3,) or a box (6,)) among
    ``tree``'s boxes, inside ``boundary``; ``None`` when the seed itself touches a box or
    leaves the boundary."""
    seed = np.asarray(seed, dtype=float).reshape(-1)
    lo, hi = (seed.copy(), seed.copy()) if len(seed) == 3 else (seed[:3].copy(), seed[3:].copy())
    boundary = np.asarray(boundary, dtype=float)
    if np.any(lo < boundary[:3]) or np.any(hi > boundary[3:]) or np.any(lo > hi):
        return None
    cap_lo = np.maximum(boundary[:3], lo - params.reach_m)
    cap_hi = np.minimum(boundary[3:], hi + params.reach_m)
    near = boxes_overlapping(tree, cap_lo, cap_hi)
    if not box_free(near, lo, hi):
        return None
    nlo, nhi = near[:, :3], near[:, 3:]
    _grow_faces(lo, hi, nlo, nhi, cap_lo, cap_hi, params.step_m)
    box = np.concatenate([lo, hi])
    return box if boxes_all_free(tree, boundary, box[None, :]) else None   # the certificate, on the tree


def _grow_faces(lo, hi, nlo, nhi, cap_lo, cap_hi, step) -> None:
    """Grow every face of [lo, hi] in place, by at most ``step`` a round, until each is blocked
    by a box (nlo, nhi) or its cap."""
    _grow_kernel(lo, hi, np.ascontiguousarray(nlo), np.ascontiguousarray(nhi), cap_lo, cap_hi, float(step), GAP_M)


@numba.njit(cache=True, nogil=True)
def _grow_kernel(lo, hi, nlo, nhi, cap_lo, cap_hi, step, gap):
    """``_grow_faces`` compiled: each round, per axis, the upper face moves to the nearest box
    ahead of it that overlaps the face across (less ``gap``), by at most ``step``; likewise the
    lower face. The rounds end when no face moves."""
    growing = True
    while growing:
        growing = False
        for axis in range(3):
            o1, o2 = (axis + 1) % 3, (axis + 2) % 3
            ahead, behind = np.inf, -np.inf
            for i in range(nlo.shape[0]):
                if nlo[i, o1] <= hi[o1] and nhi[i, o1] >= lo[o1] and nlo[i, o2] <= hi[o2] and nhi[i, o2] >= lo[o2]:
                    if nlo[i, axis] > hi[axis] and nlo[i, axis] < ahead:
                        ahead = nlo[i, axis]
                    if nhi[i, axis] < lo[axis] and nhi[i, axis] > behind:
                        behind = nhi[i, axis]
            limit = min(cap_hi[axis], ahead - gap)
            new = min(hi[axis] + step, limit)
            if new > hi[axis]:
                hi[axis], growing = new, True
            limit = max(cap_lo[axis], behind + gap)
            new = max(lo[axis] - step, limit)
            if new < lo[axis]:
                lo[axis], growing = new, True


def box_free(boxes: np.ndarray, lo, hi) -> bool:
    """True when the closed box [lo, hi] meets none of ``boxes`` (N, 6), all closed."""
    return boxes_free(boxes, np.concatenate([lo, hi])[None, :])


def boxes_free(obstacles: np.ndarray, boxes: np.ndarray) -> bool:
    """True when none of the closed ``boxes`` (M, 6) meets any closed ``obstacles`` (N, 6)."""
    if not len(obstacles) or not len(boxes):
        return True
    meet = np.all(obstacles[None, :, :3] <= boxes[:, None, 3:], axis=2) & \
        np.all(obstacles[None, :, 3:] >= boxes[:, None, :3], axis=2)
    return not bool(meet.any())


def boxes_all_free(tree, boundary: np.ndarray, boxes: np.ndarray) -> bool:
    """True when every box (n, 6) lies inside ``boundary`` and meets no box of ``tree`` (closed
    boxes; compiled, stopping at the first that meets one)."""
    boxes = np.ascontiguousarray(boxes, dtype=np.float64).reshape(-1, 6)
    return bool(_all_free_kernel(tree, np.ascontiguousarray(boundary, dtype=np.float64), boxes))


@numba.njit(cache=True, nogil=True)
def _all_free_kernel(tree, boundary, boxes) -> bool:
    for k in range(boxes.shape[0]):
        for a in range(3):
            if boxes[k, a] < boundary[a] or boxes[k, a + 3] > boundary[a + 3]:
                return False
    for k in range(boxes.shape[0]):
        if tree_meets(tree, boxes[k, :3], boxes[k, 3:]):
            return False
    return True


def outside_distance(points, box) -> np.ndarray:
    """Distance (m) of each of (M, 3) points outside the closed ``box`` (6,); 0 inside."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    gap = np.maximum(np.maximum(box[:3] - pts, pts - box[3:]), 0.0)
    return np.linalg.norm(gap, axis=1)
