"""The collision check a planner is given, and the exact segment test against a map.

Boxes and the boundary are closed sets: touching a face, an edge or a corner is a collision,
and a point on the boundary is inside the workspace. The only deviation from exact real
arithmetic is the rounding guard of ``planners.geometry.kernels`` (1e-9 m): round-off can only
ever call a segment that passes within 1e-9 m of a box blocked, never a touching or crossing
segment free.

``segments_free(map, p0, p1)`` tests segments against a map's blocks through its box tree
(``planners.geometry.boxtree``, built once per map); ``BoxChecker`` is what a planner gets: the
boxes inflated by its clearance, merged where their union is a box (``planners.geometry.merge``),
in a tree of their own, counting every check.
"""
from __future__ import annotations

import numba
import numpy as np

from planners.geometry.boxtree import BoxTree, as_points, build_tree, tree_hits
from planners.geometry.kernels import hits_box
from planners.geometry.lattice import low_face_orders
from planners.geometry.world import cached_tree, inflated_tree, map_arrays, merged_blocks, merged_split, world_tree

__all__ = ["BoxChecker", "segments_free", "segment_free", "points_free", "segments_free_tree",
           "segments_free_arrays", "segment_free_kernel", "segment_free_brute", "checker_arrays"]


@numba.njit(cache=True, nogil=True, inline="always")
def _ends_inside(boundary, ax, ay, az, bx, by, bz) -> bool:
    """Both ends inside the closed boundary."""
    return (boundary[0] <= ax <= boundary[3] and boundary[1] <= ay <= boundary[4] and boundary[2] <= az <= boundary[5]
            and boundary[0] <= bx <= boundary[3] and boundary[1] <= by <= boundary[4]
            and boundary[2] <= bz <= boundary[5])


@numba.njit(cache=True, nogil=True, inline="always")
def segment_free_kernel(boundary, tree, ax, ay, az, bx, by, bz) -> bool:
    """Both ends inside the closed boundary and no closed box of ``tree`` touched."""
    return _ends_inside(boundary, ax, ay, az, bx, by, bz) and not tree_hits(tree, ax, ay, az, bx, by, bz)


@numba.njit(cache=True, nogil=True)
def segment_free_brute(boundary, boxes, ax, ay, az, bx, by, bz) -> bool:
    """``segment_free_kernel`` by testing every box in turn: the oracle for the tree."""
    if not _ends_inside(boundary, ax, ay, az, bx, by, bz):
        return False
    for i in range(boxes.shape[0]):
        if hits_box(ax, ay, az, bx, by, bz, boxes[i, 0], boxes[i, 1], boxes[i, 2],
                 boxes[i, 3], boxes[i, 4], boxes[i, 5]):
            return False
    return True


@numba.njit(cache=True, nogil=True)
def _segments_free_loop(boundary, tree, p0, p1, out):
    for m in range(p0.shape[0]):
        out[m] = segment_free_kernel(boundary, tree, p0[m, 0], p0[m, 1], p0[m, 2],
                                     p1[m, 0], p1[m, 1], p1[m, 2])


@numba.njit(cache=True, nogil=True)
def _segments_free_brute_loop(boundary, boxes, p0, p1, out):
    for m in range(p0.shape[0]):
        out[m] = segment_free_brute(boundary, boxes, p0[m, 0], p0[m, 1], p0[m, 2],
                                    p1[m, 0], p1[m, 1], p1[m, 2])



def checker_arrays(checker) -> tuple[np.ndarray, BoxTree]:
    """A checker's ``boundary`` (6,) and the ``BoxTree`` of its ``boxes`` (its own ``tree`` when
    it has one), as the compiled loops take them."""
    tree = getattr(checker, "tree", None)
    if tree is None:
        tree = build_tree(checker.boxes)
    return np.ascontiguousarray(checker.boundary, dtype=np.float64), tree


def _checked_pair(p0, p1) -> tuple[np.ndarray, np.ndarray]:
    a, b = as_points(p0, "p0"), as_points(p1, "p1")
    if a.shape != b.shape:
        raise ValueError(f"p0 and p1 must have the same shape, got {a.shape} and {b.shape}")
    return a, b


def segments_free_tree(boundary: np.ndarray, tree: BoxTree, p0, p1) -> np.ndarray:
    """``segments_free`` on a boundary (6,) and a ``BoxTree``: p0/p1 (M, 3) -> (M,) bool."""
    a, b = _checked_pair(p0, p1)
    out = np.empty(a.shape[0], dtype=np.bool_)
    if a.shape[0]:
        _segments_free_loop(np.ascontiguousarray(boundary, dtype=np.float64), tree, a, b, out)
    return out


def segments_free_arrays(boundary: np.ndarray, boxes: np.ndarray, p0, p1) -> np.ndarray:
    """``segments_free`` on raw arrays by testing every box (the brute-force oracle):
    boundary (6,), boxes (N, 6), p0/p1 (M, 3) -> (M,) bool."""
    a, b = _checked_pair(p0, p1)
    out = np.empty(a.shape[0], dtype=np.bool_)
    if a.shape[0]:
        _segments_free_brute_loop(np.ascontiguousarray(boundary, dtype=np.float64),
                                  np.ascontiguousarray(boxes, dtype=np.float64).reshape(-1, 6), a, b, out)
    return out


BRUTE_FORCE_TESTS = 20_000_000   # segments x boxes below which a plain loop beats building a tree


def segments_free(world, p0, p1) -> np.ndarray:
    """Exact test of M segments p0[i]-p1[i] (each (M, 3), metres) against a map.

    ``world`` is a ``maps.Map`` (anything with ``boundary`` (6,) and ``blocks`` (N, 6)).
    Returns (M,) bool: True where both ends are inside the boundary and no closed box is touched.
    A few segments against a map without a tree yet are tested box by box (same answers).
    """
    boundary, boxes = map_arrays(world)
    m = len(np.atleast_2d(np.asarray(p0)))
    if cached_tree(world) is None and m * len(boxes) <= BRUTE_FORCE_TESTS:
        return segments_free_arrays(boundary, boxes, p0, p1)
    return segments_free_tree(boundary, world_tree(world), p0, p1)


def segment_free(world, a, b) -> bool:
    """Single-segment fast path of ``segments_free``."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    return bool(segment_free_kernel(map_arrays(world)[0], world_tree(world), a[0], a[1], a[2], b[0], b[1], b[2]))


def points_free(world, points) -> np.ndarray:
    """(M, 3) points -> (M,) bool: inside the closed boundary and in no closed box."""
    pts = as_points(points, "points")
    return segments_free(world, pts, pts)


class BoxChecker:
    """The collision check a planner is given: boxes inflated by ``clearance`` metres.

    Counts every segment it checks in ``checks``; ``tree`` is the ``BoxTree`` of the inflated
    boxes, built once. Tests may pass any object with the same ``segments_free`` /
    ``segment_free`` / ``boundary`` / ``boxes`` members (a tree is then built from ``boxes``).
    """

    def __init__(self, world, clearance: float = 0.0):
        if not np.isfinite(clearance) or clearance < 0:
            raise ValueError(f"clearance must be a finite number >= 0 m, got {clearance}")
        boundary, blocks = map_arrays(world)
        # the free space decides, not the way it is cut into boxes: pieces of one box are one
        boxes = merged_blocks(world)
        self._merged = len(boxes) < len(blocks)
        self._world = world
        self.clearance = float(clearance)
        self.boundary = boundary
        self.boxes = np.ascontiguousarray(
            np.hstack([boxes[:, :3] - clearance, boxes[:, 3:] + clearance]) if len(boxes) else boxes)
        self._shared: dict = {}   # the tree, built on first use and shared by copy()
        self.checks = 0

    @property
    def tree(self) -> BoxTree:
        """The ``BoxTree`` of the inflated boxes, built on first use with the split of the map's
        own tree (``world_tree``, built once per map): O(N) for each clearance."""
        if "tree" not in self._shared:
            # the map's own tree's split, reused for every clearance (carried over to merged boxes)
            def make():
                order = merged_split(self._world) if self._merged else world_tree(self._world).index
                return build_tree(self.boxes, order=order)
            self._shared["tree"] = inflated_tree(self._world, self.clearance, make)
        return self._shared["tree"]

    def low_face_orders(self) -> np.ndarray:
        """``planners.geometry.lattice.low_face_orders`` of the inflated boxes, computed once
        (shared by copies)."""
        if "orders" not in self._shared:
            self._shared["orders"] = low_face_orders(self.boxes)
        return self._shared["orders"]

    def copy(self) -> "BoxChecker":
        """A checker on the same boxes and tree with its own ``checks`` count, starting at 0."""
        other = object.__new__(BoxChecker)
        other.__dict__.update(self.__dict__)
        other.checks = 0
        return other

    def segments_free(self, p0, p1) -> np.ndarray:
        out = segments_free_tree(self.boundary, self.tree, p0, p1)
        self.checks += len(out)
        return out

    def segment_free(self, a, b) -> bool:
        self.checks += 1
        return bool(segment_free_kernel(self.boundary, self.tree, a[0], a[1], a[2], b[0], b[1], b[2]))

    def point_free(self, p) -> bool:
        """Box by box, with no tree (cheap for the few points a problem checks up front)."""
        self.checks += 1
        return bool(segment_free_brute(self.boundary, self.boxes, p[0], p[1], p[2], p[0], p[1], p[2]))
