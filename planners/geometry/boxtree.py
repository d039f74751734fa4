"""Boxes in a flat bounding-volume hierarchy (``BoxTree``) with a uniform grid, and its queries.

A complete binary tree in heap order, built by halving each node's boxes at the median of their
centres along its longest axis, a few boxes per leaf, walked without a stack. Why this and not
a uniform grid alone: box sizes in one world range from centimetres to the whole map (a grid's
cell size suits one of them), the build is a compiled selection per node (O(N log N): 0.2 s for
a million boxes), and the walk needs no per-query memory. (Ordering by a Morton curve instead
built faster but gave nodes with ragged, overlapping bounds.) A node's bounds contain its boxes
grown by the guard (IEEE arithmetic is monotone), so a node whose bounds the segment's bounding
box misses holds no box the segment could touch; boxes get the exact test, so the answers are
exactly those of testing every box (``planners.collision.segment_free_brute``, the oracle in
the tests). Short segments are answered from the grid (``planners.geometry.grid``).

The kernels are compiled with numba and need no temporaries, so memory stays O(M) however many
segments and boxes are checked.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from planners.geometry.grid import GRID_MAX_TESTS, GRID_QUERY_CELLS, _build_grid, _grid_cell
from planners.geometry.kernels import ROUNDING_GUARD_M, hits_box, read_only

LEAF_BOXES = 4          # boxes per leaf of a BoxTree
SMALL_WORLD_BOXES = 32  # up to this many boxes the tree is one leaf: a plain loop is fastest


class BoxTree(NamedTuple):
    """Boxes in a flat bounding-volume hierarchy plus a uniform grid (see the module docstring).

    Packed in two arrays, because every field of a tuple travels into each compiled query
    (nine separate arrays made a check 2.5x slower on the small bundled maps than three):

    ``geo`` float64 (1 + n_nodes + rows, 6): row 0 = [grid origin x, y, z (m), grid cells per
    metre, n_nodes, boxes per leaf]; then ``nodes``: node bounds grown by ROUNDING_GUARD_M in
    heap order (children of i are 2i+1, 2i+2; the leaves last); then ``boxes``: the boxes in
    leaf order. Padding rows and empty nodes have lower bounds +inf and upper bounds -inf, so
    no test ever hits them.

    ``ints`` int64: [rows, grid dims x, y, z (0: no grid), C+1, R, L, then ``index`` (rows: each
    box row's index in the original array, -1 for padding), the grid's CSR start (C+1), its
    box rows (R), and the L "large" rows that span too many cells to register].
    """

    geo: np.ndarray
    ints: np.ndarray

    @property
    def n_nodes(self) -> int:
        return int(self.geo[0, 4])

    @property
    def nodes(self) -> np.ndarray:
        return self.geo[1:1 + self.n_nodes]

    @property
    def boxes(self) -> np.ndarray:
        return self.geo[1 + self.n_nodes:]

    @property
    def index(self) -> np.ndarray:
        return self.ints[7:7 + int(self.ints[0])]


@numba.njit(cache=True, nogil=True)
def tree_box(tree, r):
    """Row r of a tree's boxes (xmin..zmax), inside compiled code."""
    return tree.geo[1 + int(tree.geo[0, 4]) + r]


@numba.njit(cache=True, nogil=True)
def _select(order, c, first, last, kth, axis):
    """Reorder rows first..last-1 of ``c`` (box centres) and ``order`` alike so that row kth
    holds the centre that would be there if sorted along ``axis``, with no larger key before it
    and no smaller one after it (Hoare's selection, median-of-three pivots)."""
    lo, hi = first, last - 1
    while lo < hi:
        mid = (lo + hi) >> 1
        a, b, m = c[lo, axis], c[mid, axis], c[hi, axis]
        pivot = max(min(a, b), min(max(a, b), m))
        i, j = lo, hi
        while i <= j:
            while c[i, axis] < pivot:
                i += 1
            while c[j, axis] > pivot:
                j -= 1
            if i <= j:
                order[i], order[j] = order[j], order[i]
                for d in range(3):
                    c[i, d], c[j, d] = c[j, d], c[i, d]
                i += 1
                j -= 1
        if kth <= j:
            hi = j
        elif kth >= i:
            lo = i
        else:
            return


@numba.njit(cache=True, nogil=True)
def _kd_order(centre, per_leaf):
    """Row order of a balanced kd split: each node's rows are halved at the median of the box
    centres along the node's longest axis (rows past the real boxes are padding)."""
    rows = centre.shape[0]
    c = centre.copy()
    order = np.arange(rows)
    size = rows
    while size > per_leaf:
        for first in range(0, rows, size):
            lo0 = lo1 = lo2 = np.inf
            hi0 = hi1 = hi2 = -np.inf
            for r in range(first, first + size):
                lo0, hi0 = min(lo0, c[r, 0]), max(hi0, c[r, 0])
                lo1, hi1 = min(lo1, c[r, 1]), max(hi1, c[r, 1])
                lo2, hi2 = min(lo2, c[r, 2]), max(hi2, c[r, 2])
            axis = 0
            if hi1 - lo1 > hi0 - lo0:
                axis = 1
            if hi2 - lo2 > max(hi0 - lo0, hi1 - lo1):
                axis = 2
            _select(order, c, first, first + size, first + size // 2, axis)
        size //= 2
    return order


@numba.njit(cache=True, nogil=True)
def _node_bounds(rows, per_leaf, leaves, guard):
    """Bounds of every node (heap order, leaves last), grown by ``guard`` as ``hits_box`` grows a
    box, so each node contains its guarded boxes."""
    nodes = np.empty((2 * leaves - 1, 6))
    first_leaf = leaves - 1
    for leaf in range(leaves):
        i = first_leaf + leaf
        for d in range(3):
            lo, hi = np.inf, -np.inf
            for r in range(leaf * per_leaf, (leaf + 1) * per_leaf):
                lo = min(lo, rows[r, d])
                hi = max(hi, rows[r, d + 3])
            nodes[i, d] = lo - guard
            nodes[i, d + 3] = hi + guard
    for i in range(first_leaf - 1, -1, -1):
        for d in range(3):
            nodes[i, d] = min(nodes[2 * i + 1, d], nodes[2 * i + 2, d])
            nodes[i, d + 3] = max(nodes[2 * i + 1, d + 3], nodes[2 * i + 2, d + 3])
    return nodes


@numba.njit(cache=True, nogil=True)
def _gather_rows(boxes, order, out):
    """out[r] = boxes[order[r]] (padding rows, order >= len(boxes) or < 0, empty); returns the
    index of each row (-1 for padding)."""
    index = np.empty(order.shape[0], dtype=np.int64)
    n = boxes.shape[0]
    for r in range(order.shape[0]):
        o = order[r]
        if 0 <= o < n:
            out[r] = boxes[o]
            index[r] = o
        else:
            out[r, :3] = np.inf
            out[r, 3:] = -np.inf
            index[r] = -1
    return index


def tree_rows(n: int) -> int:
    """The rows (boxes and padding) of a ``BoxTree`` over n boxes: two sets of boxes with as
    many rows can share a split (``build_tree``'s ``order``)."""
    per_leaf, leaves = _layout(n)
    return per_leaf * leaves


def _layout(n: int) -> tuple[int, int]:
    """(boxes per leaf, leaves) for n boxes."""
    per_leaf = max(n, 1) if n <= SMALL_WORLD_BOXES else LEAF_BOXES
    leaves = 1
    while leaves * per_leaf < n:
        leaves *= 2
    return per_leaf, leaves


def build_tree(boxes, order: np.ndarray | None = None) -> BoxTree:
    """A ``BoxTree`` over (N, 6) boxes (xmin..zmax); O(N log N), compiled.

    ``order``: the ``index`` of another tree over boxes with the same centres (e.g. the same
    boxes inflated by a clearance) to reuse its split instead of computing one: O(N).
    """
    boxes = np.ascontiguousarray(np.asarray(boxes, dtype=np.float64).reshape(-1, 6))
    n = len(boxes)
    per_leaf, leaves = _layout(n)
    rows = leaves * per_leaf
    if order is not None and len(order) == rows:
        order = np.asarray(order)
    elif n > per_leaf:
        centre = np.empty((rows, 3))
        centre[:n] = boxes[:, :3] * 0.5 + boxes[:, 3:] * 0.5   # halves first: no overflow near 1e308
        centre[n:] = centre[0]  # padding rows: never hit, so any place will do
        order = _kd_order(centre, per_leaf)
    else:
        order = np.arange(rows)
    n_nodes = 2 * leaves - 1
    geo = np.empty((1 + n_nodes + rows, 6))
    sorted_boxes = geo[1 + n_nodes:]
    index = _gather_rows(read_only(boxes), np.asarray(order, dtype=np.int64), sorted_boxes)
    geo[1:1 + n_nodes] = _node_bounds(sorted_boxes, per_leaf, leaves, ROUNDING_GUARD_M)
    grid_f, grid = _build_grid(sorted_boxes, n)
    geo[0] = [*grid_f, n_nodes, per_leaf]
    ints = np.concatenate([[rows], grid[:6], index, grid[6:]]).astype(np.int64)
    return BoxTree(geo, ints)


@numba.njit(cache=True, nogil=True)
def _next_subtree(i):
    """The node after the subtree of node i in a stackless walk of a heap-ordered tree: up while
    i is a right child, then over to its right sibling; 0 when the walk is over."""
    while i > 0 and (i & 1) == 0:
        i = (i - 1) >> 1
    return i + 1 if i > 0 else 0


@numba.njit(cache=True, nogil=True)
def tree_hits(tree, ax, ay, az, bx, by, bz) -> bool:
    """True when the closed segment a-b touches any box of ``tree`` (guarded, as ``hits_box``).

    Inner nodes are only tested against the segment's bounding box (their bounds are stored
    grown by the guard, so they contain every guarded box below them): six comparisons, and
    exact, so no box the segment touches is ever skipped. Leaf boxes get the full slab test.
    """
    geo = tree.geo
    n_nodes = int(geo[0, 4])
    b0 = 1 + n_nodes                      # first box row in geo
    first_leaf = n_nodes // 2
    if first_leaf == 0:  # one leaf (a small world): the plain loop
        for r in range(b0, geo.shape[0]):
            if hits_box(ax, ay, az, bx, by, bz, geo[r, 0], geo[r, 1], geo[r, 2], geo[r, 3], geo[r, 4], geo[r, 5]):
                return True
        return False
    per_leaf = int(geo[0, 5])
    x0, x1 = min(ax, bx), max(ax, bx)
    y0, y1 = min(ay, by), max(ay, by)
    z0, z1 = min(az, bz), max(az, bz)
    g = tree.ints
    if g[1] > 0:
        inv = geo[0, 3]
        i0, i1 = _grid_cell(x0, geo[0, 0], inv, g[1]), _grid_cell(x1, geo[0, 0], inv, g[1])
        j0, j1 = _grid_cell(y0, geo[0, 1], inv, g[2]), _grid_cell(y1, geo[0, 1], inv, g[2])
        k0, k1 = _grid_cell(z0, geo[0, 2], inv, g[3]), _grid_cell(z1, geo[0, 2], inv, g[3])
        start = 7 + g[0]
        cells = start + g[4]
        total = g[6]
        if (i1 - i0 + 1) * (j1 - j0 + 1) * (k1 - k0 + 1) <= GRID_QUERY_CELLS:
            for gi in range(i0, i1 + 1):
                for gj in range(j0, j1 + 1):
                    for gk in range(k0, k1 + 1):
                        c = (gi * g[2] + gj) * g[3] + gk
                        total += g[start + c + 1] - g[start + c]
        else:
            total = GRID_MAX_TESTS + 1
        if total <= GRID_MAX_TESTS:
            # every box whose guarded bounds meet the segment's bounding box is in these cells
            for gi in range(i0, i1 + 1):
                for gj in range(j0, j1 + 1):
                    for gk in range(k0, k1 + 1):
                        c = (gi * g[2] + gj) * g[3] + gk
                        for m in range(g[start + c], g[start + c + 1]):
                            r = b0 + g[cells + m]
                            if hits_box(ax, ay, az, bx, by, bz, geo[r, 0], geo[r, 1], geo[r, 2], geo[r, 3], geo[r, 4],
                                     geo[r, 5]):
                                return True
            for m in range(cells + g[5], cells + g[5] + g[6]):
                r = b0 + g[m]
                if hits_box(ax, ay, az, bx, by, bz, geo[r, 0], geo[r, 1], geo[r, 2], geo[r, 3], geo[r, 4], geo[r, 5]):
                    return True
            return False
    i = 0
    while True:
        n = 1 + i
        if not (geo[n, 0] > x1 or geo[n, 3] < x0 or geo[n, 1] > y1 or geo[n, 4] < y0
                or geo[n, 2] > z1 or geo[n, 5] < z0):
            if i < first_leaf:
                i = 2 * i + 1
                continue
            r0 = b0 + (i - first_leaf) * per_leaf
            for r in range(r0, r0 + per_leaf):
                if hits_box(ax, ay, az, bx, by, bz, geo[r, 0], geo[r, 1], geo[r, 2], geo[r, 3], geo[r, 4], geo[r, 5]):
                    return True
        i = _next_subtree(i)
        if i == 0:
            return False


@numba.njit(cache=True, nogil=True)
def _gap2(p, lo0, lo1, lo2, hi0, hi1, hi2) -> float:
    """Squared distance from point p to a closed box (0 inside)."""
    g0 = max(lo0 - p[0], p[0] - hi0, 0.0)
    g1 = max(lo1 - p[1], p[1] - hi1, 0.0)
    g2 = max(lo2 - p[2], p[2] - hi2, 0.0)
    return g0 * g0 + g1 * g1 + g2 * g2


@numba.njit(cache=True, nogil=True)
def nearest_boxes(tree, p, k, rows, dist2) -> int:
    """The up to ``k`` boxes of ``tree`` nearest to point p: their rows in ``tree.boxes``
    (``tree_box(tree, row)`` inside compiled code) into
    ``rows`` and squared distances into ``dist2``, nearest first; returns how many."""
    geo = tree.geo
    n_nodes = int(geo[0, 4])
    b0 = 1 + n_nodes
    first_leaf = n_nodes // 2
    per_leaf = int(geo[0, 5])
    index = tree.ints[7:7 + tree.ints[0]]
    found = 0
    i = 0
    while True:
        n = 1 + i
        d = _gap2(p, geo[n, 0], geo[n, 1], geo[n, 2], geo[n, 3], geo[n, 4], geo[n, 5])
        if d < np.inf and (found < k or d <= dist2[k - 1]):
            if i < first_leaf:
                i = 2 * i + 1
                continue
            r0 = (i - first_leaf) * per_leaf
            for r in range(r0, r0 + per_leaf):
                q = b0 + r
                g = _gap2(p, geo[q, 0], geo[q, 1], geo[q, 2], geo[q, 3], geo[q, 4], geo[q, 5])
                # ties go to the lower original index, so the answer does not depend on the tree
                if not g < np.inf or (found == k and (g > dist2[k - 1] or
                                                      (g == dist2[k - 1] and index[r] > index[rows[k - 1]]))):
                    continue
                slot = found if found < k else k - 1
                while slot > 0 and (dist2[slot - 1] > g or (dist2[slot - 1] == g and index[rows[slot - 1]] > index[r])):
                    rows[slot], dist2[slot] = rows[slot - 1], dist2[slot - 1]
                    slot -= 1
                rows[slot], dist2[slot] = r, g
                found = min(found + 1, k)
        i = _next_subtree(i)
        if i == 0:
            return found


@numba.njit(cache=True, nogil=True)
def tree_overlapping(tree, lo, hi, out) -> int:
    """Rows of ``tree.boxes`` whose closed bounds meet the closed box [lo, hi], into ``out``
    (sized to the tree's rows); returns how many. For compiled callers (``overlapping_rows``
    is the Python one); padding rows are never among them."""
    return _walk_overlapping(tree, lo, hi, out, False)


@numba.njit(cache=True, nogil=True)
def tree_meets(tree, lo, hi) -> bool:
    """Whether any box of ``tree`` meets the closed box [lo, hi] (closed bounds, as
    ``tree_overlapping`` tests them), stopping at the first."""
    return _walk_overlapping(tree, lo, hi, np.empty(1, dtype=np.int64), True) > 0


@numba.njit(cache=True, nogil=True)
def _walk_overlapping(tree, lo, hi, out, first_only) -> int:
    """The stackless walk both use: rows meeting [lo, hi] into ``out``, how many; with
    ``first_only``, it returns at the first."""
    geo = tree.geo
    n_nodes = int(geo[0, 4])
    b0 = 1 + n_nodes
    first_leaf = n_nodes // 2
    per_leaf = int(geo[0, 5]) if first_leaf > 0 else geo.shape[0] - b0
    found = 0
    i = 0
    while True:
        n = 1 + i
        if first_leaf == 0 or not (geo[n, 0] > hi[0] or geo[n, 3] < lo[0] or geo[n, 1] > hi[1]
                                   or geo[n, 4] < lo[1] or geo[n, 2] > hi[2] or geo[n, 5] < lo[2]):
            if i < first_leaf:
                i = 2 * i + 1
                continue
            r0 = b0 + (i - first_leaf) * per_leaf
            for r in range(r0, min(r0 + per_leaf, geo.shape[0])):
                if not (geo[r, 0] > hi[0] or geo[r, 3] < lo[0] or geo[r, 1] > hi[1] or geo[r, 4] < lo[1]
                        or geo[r, 2] > hi[2] or geo[r, 5] < lo[2]):
                    out[found] = r - b0
                    found += 1
                    if first_only:
                        return found
        if first_leaf == 0:
            return found
        i = _next_subtree(i)
        if i == 0:
            return found


def overlapping_rows(tree: BoxTree, lo, hi) -> np.ndarray:
    """The rows of ``tree.boxes`` whose closed bounds meet the closed box [lo, hi] (metres)."""
    lo = np.ascontiguousarray(lo, dtype=float).reshape(3)
    hi = np.ascontiguousarray(hi, dtype=float).reshape(3)
    rows = np.empty(max(len(tree.boxes), 1), dtype=np.int64)
    return rows[:tree_overlapping(tree, lo, hi, rows)]


def boxes_overlapping(tree: BoxTree, lo, hi) -> np.ndarray:
    """The boxes (M, 6) of ``tree`` whose closed bounds meet the closed box [lo, hi] (metres)."""
    return tree.boxes[overlapping_rows(tree, lo, hi)].copy()

@numba.njit(cache=True, nogil=True)
def _distance_loop(tree, pts, out):
    rows = np.empty(1, dtype=np.int64)
    d2 = np.empty(1)
    for m in range(pts.shape[0]):
        out[m] = math.sqrt(d2[0]) if nearest_boxes(tree, pts[m], 1, rows, d2) else np.inf


def as_points(p, name: str) -> np.ndarray:
    """``p`` as a contiguous (M, 3) float64 array (one point may be given as (3,)); ValueError
    naming ``name`` otherwise."""
    arr = np.ascontiguousarray(np.asarray(p, dtype=np.float64))
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (M, 3), got {np.shape(p)}")
    return arr


def distance_to_boxes(points, boxes) -> np.ndarray:
    """Euclidean distance (metres) from each of (M, 3) points to the nearest box.

    ``boxes``: (N, 6) array or a ``BoxTree``. 0 inside or on a box; ``inf`` when there are none.
    """
    pts = as_points(points, "points")
    tree = boxes if isinstance(boxes, BoxTree) else build_tree(boxes)
    out = np.empty(len(pts))
    if len(pts):
        _distance_loop(tree, pts, out)
    return out


