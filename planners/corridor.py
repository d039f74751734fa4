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

from planners.geometry.boxtree import BoxTree, tree_box, tree_meets, tree_overlapping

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
    if not boxes_all_free(tree, boundary, np.concatenate([lo, hi])[None, :]):
        return None
    rows = np.empty(max(len(tree.boxes), 1), dtype=np.int64)
    _grow_kernel(tree, lo, hi, cap_lo, cap_hi, float(params.step_m), GAP_M, rows)
    box = np.concatenate([lo, hi])
    return box if boxes_all_free(tree, boundary, box[None, :]) else None   # the certificate, on the tree


@numba.njit(cache=True, nogil=True)
def _grow_kernel(tree, lo, hi, cap_lo, cap_hi, step, gap, rows):
    """Grow every face of [lo, hi] in place: each round, per axis, the upper face moves to the
    nearest box ahead of it that overlaps the face across (less ``gap``), by at most ``step``;
    likewise the lower face; the rounds end when no face moves. Only the boxes in the slab a
    face could move through this round (``step`` and ``gap`` deep) can stop it, so each face
    asks the tree for that slab alone: the cost follows the boxes round the corridor, not
    those within its reach."""
    slab_lo = np.empty(3)
    slab_hi = np.empty(3)
    growing = True
    while growing:
        growing = False
        for axis in range(3):
            for upper in (True, False):
                for d in range(3):
                    slab_lo[d], slab_hi[d] = lo[d], hi[d]
                if upper:   # no further than the cap: a box beyond it cannot stop the face
                    slab_lo[axis], slab_hi[axis] = hi[axis], min(hi[axis] + step + 2 * gap, cap_hi[axis])
                else:
                    slab_lo[axis], slab_hi[axis] = max(lo[axis] - step - 2 * gap, cap_lo[axis]), lo[axis]
                found = tree_overlapping(tree, slab_lo, slab_hi, rows)
                nearest = np.inf if upper else -np.inf
                for q in range(found):
                    b = tree_box(tree, rows[q])
                    if upper and b[axis] > hi[axis] and b[axis] < nearest:
                        nearest = b[axis]
                    if not upper and b[axis + 3] < lo[axis] and b[axis + 3] > nearest:
                        nearest = b[axis + 3]
                if upper:
                    new = min(hi[axis] + step, min(cap_hi[axis], nearest - gap))
                    if new > hi[axis]:
                        hi[axis], growing = new, True
                else:
                    new = max(lo[axis] - step, max(cap_lo[axis], nearest + gap))
                    if new < lo[axis]:
                        lo[axis], growing = new, True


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
