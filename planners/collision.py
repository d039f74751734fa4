"""Exact segment/box collision checks (slab method) for a point robot.

Boxes and the boundary are closed sets: touching a face, an edge or a corner is a collision,
and a point on the boundary is inside the workspace. The only deviation from exact real
arithmetic is a rounding guard: every box is grown by ``ROUNDING_GUARD_M`` (1e-9 m) on each
side, so floating-point round-off can only ever call a segment that passes within 1e-9 m of a
box blocked, never a touching or crossing segment free.

Broad phase: the boxes are kept in a flat bounding-volume hierarchy (``BoxTree``): a complete
binary tree in heap order, built by halving each node's boxes at the median of their centres
along its longest axis, a few boxes per leaf, walked without a stack. Why this and not a
uniform grid: box sizes in one world range from centimetres to the whole map (a grid's cell
size suits one of them), the build is a compiled selection per node (O(N log N): 0.2 s for a
million boxes), and the walk needs no per-query memory. (Ordering by a Morton curve instead built faster but gave nodes with
ragged, overlapping bounds.) A node's bounds contain its boxes grown by the guard (IEEE
arithmetic is monotone), so a node whose bounds the segment's bounding box misses holds no box
the segment could touch; boxes get the exact test, so the answers are exactly those of testing
every box (``segment_free_brute``, kept as the oracle in the tests).

The kernels are compiled with numba and need no temporaries, so memory stays O(M) however
many segments and boxes are checked.
"""
from __future__ import annotations

import contextlib
import math
import weakref
from typing import NamedTuple

import numba
import numpy as np

ROUNDING_GUARD_M = 1e-9
LEAF_BOXES = 4          # boxes per leaf of a BoxTree
SMALL_WORLD_BOXES = 32  # up to this many boxes the tree is one leaf: a plain loop is fastest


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


@numba.njit(cache=True, nogil=True, inline="always")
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
    """Bounds of every node (heap order, leaves last), grown by ``guard`` as ``_hits`` grows a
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
    index = _gather_rows(boxes, np.asarray(order, dtype=np.int64), sorted_boxes)
    geo[1:1 + n_nodes] = _node_bounds(sorted_boxes, per_leaf, leaves, ROUNDING_GUARD_M)
    grid_f, grid = _build_grid(sorted_boxes, n)
    geo[0] = [*grid_f, n_nodes, per_leaf]
    ints = np.concatenate([[rows], grid[:6], index, grid[6:]]).astype(np.int64)
    return BoxTree(geo, ints)


GRID_MIN_BOXES = 256      # below this the tree alone is as fast
GRID_BOXES_PER_CELL = 2.0  # target occupancy that sizes the cells
GRID_MAX_SPAN = 64        # a box overlapping more cells than this is not registered ("large")
GRID_MAX_LARGE = 64       # ... and with more large boxes than this the grid is not used
GRID_QUERY_CELLS = 8      # segments whose bounding box covers more cells use the tree
GRID_MAX_TESTS = 24       # ... and so do those whose cells hold more boxes than this (clustered worlds)


@numba.njit(cache=True, nogil=True, inline="always")
def _grid_cell(x, lo, inv, dim):
    """Cell of coordinate x along one axis, clamped to 0..dim-1 (monotone in x)."""
    f = (x - lo) * inv
    if not f >= 0.0:
        return 0
    if f >= dim:
        return dim - 1
    return int(f)


@numba.njit(cache=True, nogil=True)
def _grid_extent(boxes, guard):
    """Bounds (6,) of the real rows grown by twice the guard."""
    out = np.empty(6)
    out[:3], out[3:] = np.inf, -np.inf
    for r in range(boxes.shape[0]):
        if boxes[r, 0] < np.inf:
            for d in range(3):
                out[d] = min(out[d], boxes[r, d] - 2 * guard)
                out[d + 3] = max(out[d + 3], boxes[r, d + 3] + 2 * guard)
    return out


@numba.njit(cache=True, nogil=True)
def _grid_fill(boxes, lo, inv, dims, guard, max_span):
    """CSR lists of the rows in each cell, from each row's bounds grown by ``guard`` exactly as
    ``_hits`` grows them (rows spanning more than ``max_span`` cells are returned apart)."""
    n = boxes.shape[0]
    ranges = np.full((n, 6), -1, dtype=np.int64)
    ncell = dims[0] * dims[1] * dims[2]
    count = np.zeros(ncell + 1, dtype=np.int64)
    large = np.zeros(n, dtype=np.bool_)
    for r in range(n):
        if not boxes[r, 0] < np.inf:
            continue
        for d in range(3):
            ranges[r, d] = _grid_cell(boxes[r, d] - guard, lo[d], inv, dims[d])
            ranges[r, d + 3] = _grid_cell(boxes[r, d + 3] + guard, lo[d], inv, dims[d])
        span = (ranges[r, 3] - ranges[r, 0] + 1) * (ranges[r, 4] - ranges[r, 1] + 1) * (ranges[r, 5] - ranges[r, 2] + 1)
        if span > max_span:
            large[r] = True
            continue
        for i in range(ranges[r, 0], ranges[r, 3] + 1):
            for j in range(ranges[r, 1], ranges[r, 4] + 1):
                for k in range(ranges[r, 2], ranges[r, 5] + 1):
                    count[(i * dims[1] + j) * dims[2] + k + 1] += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    fill = count[:-1].copy()
    rows = np.empty(count[ncell], dtype=np.int64)
    for r in range(n):
        if ranges[r, 0] < 0 or large[r]:
            continue
        for i in range(ranges[r, 0], ranges[r, 3] + 1):
            for j in range(ranges[r, 1], ranges[r, 4] + 1):
                for k in range(ranges[r, 2], ranges[r, 5] + 1):
                    c = (i * dims[1] + j) * dims[2] + k
                    rows[fill[c]] = r
                    fill[c] += 1
    return count, rows, np.flatnonzero(large)


def _no_grid():
    return np.zeros(4), np.zeros(6, dtype=np.int64)


def _pack_grid(lo, inv, dims, start, rows, large):
    """(origin and cells per metre (4,), [dims, C+1, R, L, start, rows, large])."""
    head = np.array([*dims, len(start), len(rows), len(large)], dtype=np.int64)
    return np.array([*lo, inv]), np.concatenate([head, start, rows, large]).astype(np.int64)


def _build_grid(rows: np.ndarray, n: int):
    """A uniform grid over the boxes for short segments: cells sized for about
    GRID_BOXES_PER_CELL boxes each (by the boxes' bounding volume), at most ~4N cells."""
    if n < GRID_MIN_BOXES:
        return _no_grid()
    bounds = _grid_extent(rows, ROUNDING_GUARD_M)
    lo, hi = bounds[:3], bounds[3:]
    ext = np.maximum(hi - lo, 1e-9)
    if not np.all(np.isfinite(ext)):
        return _no_grid()
    step = float(np.exp((np.log(ext).sum() + np.log(GRID_BOXES_PER_CELL / n)) / 3))
    for _ in range(3):  # thin axes count once: spread the cells over the others
        thick = ext > step
        if not thick.any():
            break
        step = max(step, float(np.exp((np.log(ext[thick]).sum() + np.log(GRID_BOXES_PER_CELL / n)) / thick.sum())))
    dims = np.maximum(np.ceil(ext / step), 1).astype(np.int64)
    if np.prod(dims.astype(float)) > 4 * n + 64:
        return _no_grid()
    inv = 1.0 / step
    start, cell_rows, large = _grid_fill(rows, lo, inv, dims, ROUNDING_GUARD_M, GRID_MAX_SPAN)
    if len(large) > GRID_MAX_LARGE:
        return _no_grid()
    return _pack_grid(lo, inv, dims, start, cell_rows, large)


@numba.njit(cache=True, nogil=True, inline="always")
def _next_subtree(i):
    """The node after the subtree of node i in a stackless walk of a heap-ordered tree: up while
    i is a right child, then over to its right sibling; 0 when the walk is over."""
    while i > 0 and (i & 1) == 0:
        i = (i - 1) >> 1
    return i + 1 if i > 0 else 0


@numba.njit(cache=True, nogil=True, inline="always")
def tree_hits(tree, ax, ay, az, bx, by, bz) -> bool:
    """True when the closed segment a-b touches any box of ``tree`` (guarded, as ``_hits``).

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
            if _hits(ax, ay, az, bx, by, bz, geo[r, 0], geo[r, 1], geo[r, 2], geo[r, 3], geo[r, 4], geo[r, 5]):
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
                            if _hits(ax, ay, az, bx, by, bz, geo[r, 0], geo[r, 1], geo[r, 2], geo[r, 3], geo[r, 4],
                                     geo[r, 5]):
                                return True
            for m in range(cells + g[5], cells + g[5] + g[6]):
                r = b0 + g[m]
                if _hits(ax, ay, az, bx, by, bz, geo[r, 0], geo[r, 1], geo[r, 2], geo[r, 3], geo[r, 4], geo[r, 5]):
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
                if _hits(ax, ay, az, bx, by, bz, geo[r, 0], geo[r, 1], geo[r, 2], geo[r, 3], geo[r, 4], geo[r, 5]):
                    return True
        i = _next_subtree(i)
        if i == 0:
            return False


@numba.njit(cache=True, nogil=True, inline="always")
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
def _overlapping(tree, lo, hi, out) -> int:
    """Rows of ``tree.boxes`` whose closed bounds meet the closed box [lo, hi], into ``out``
    (sized to the tree's rows); returns how many."""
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
    return rows[:_overlapping(tree, lo, hi, rows)]


def boxes_overlapping(tree: BoxTree, lo, hi) -> np.ndarray:
    """The boxes (M, 6) of ``tree`` whose closed bounds meet the closed box [lo, hi] (metres)."""
    return tree.boxes[overlapping_rows(tree, lo, hi)].copy()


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
        if _hits(ax, ay, az, bx, by, bz, boxes[i, 0], boxes[i, 1], boxes[i, 2],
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


@numba.njit(cache=True, nogil=True)
def _distance_loop(tree, pts, out):
    rows = np.empty(1, dtype=np.int64)
    d2 = np.empty(1)
    for m in range(pts.shape[0]):
        out[m] = math.sqrt(d2[0]) if nearest_boxes(tree, pts[m], 1, rows, d2) else np.inf


def _as_points(p, name: str) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(p, dtype=np.float64))
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (M, 3), got {np.shape(p)}")
    return arr


_TREES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _geometry(world) -> tuple[np.ndarray, np.ndarray]:
    boundary = np.ascontiguousarray(world.boundary, dtype=np.float64)
    boxes = np.ascontiguousarray(np.asarray(world.blocks, dtype=np.float64).reshape(-1, 6))
    return boundary, boxes


def _cached_tree(world) -> BoxTree | None:
    try:
        return _TREES.get(world)
    except TypeError:  # not weak-referenceable: never cached
        return None


@numba.njit(cache=True, nogil=True)
def _merge_sorted(s: np.ndarray, a: int) -> np.ndarray:
    """Boxes sorted by cross-section (the other two axes' bounds) and then by their low face on
    axis ``a``: each run with one cross-section whose intervals on ``a`` touch or overlap is
    one box (their union is exactly that box)."""
    o1, o2 = (a + 1) % 3, (a + 2) % 3
    out = np.empty_like(s)
    m = 0
    for i in range(s.shape[0]):
        if (m > 0 and out[m - 1, o1] == s[i, o1] and out[m - 1, o1 + 3] == s[i, o1 + 3]
                and out[m - 1, o2] == s[i, o2] and out[m - 1, o2 + 3] == s[i, o2 + 3]
                and s[i, a] <= out[m - 1, a + 3]):
            out[m - 1, a + 3] = max(out[m - 1, a + 3], s[i, a + 3])
        else:
            out[m] = s[i]
            m += 1
    return out[:m]


def merge_boxes(boxes: np.ndarray) -> np.ndarray:
    """The same closed set with fewer boxes: boxes that share a cross-section and touch or
    overlap along the third axis are merged, along x, y and z in turn until none merges (a map
    whose blocks were cut into pieces gets its blocks back). Exact: only unions that are boxes
    are formed, from the same numbers. When nothing merges, the boxes come back in their order."""
    b = np.ascontiguousarray(boxes, dtype=np.float64).reshape(-1, 6)
    out = b
    while len(out) > 1:
        n = len(out)
        for a in range(3):
            o1, o2 = (a + 1) % 3, (a + 2) % 3
            order = np.lexsort((out[:, a], out[:, o2 + 3], out[:, o2], out[:, o1 + 3], out[:, o1]))
            out = _merge_sorted(np.ascontiguousarray(out[order]), a)
        if len(out) == n:
            break
    return b if len(out) == len(b) else out


_MERGED: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def merged_blocks(world) -> np.ndarray:
    """``merge_boxes`` of a map's blocks, once per map object (kept while the map lives)."""
    try:
        cached = _MERGED.get(world)
    except TypeError:
        cached = None
    if cached is None:
        cached = merge_boxes(_geometry(world)[1])
        with contextlib.suppress(TypeError):
            _MERGED[world] = cached
    return cached


def world_tree(world) -> BoxTree:
    """The ``BoxTree`` of a map's blocks, built once per map object (kept while the map lives)."""
    tree = _cached_tree(world)
    if tree is None:
        tree = build_tree(_geometry(world)[1])
        with contextlib.suppress(TypeError):
            _TREES[world] = tree
    return tree


def checker_arrays(checker) -> tuple[np.ndarray, BoxTree]:
    """A checker's ``boundary`` (6,) and the ``BoxTree`` of its ``boxes`` (its own ``tree`` when
    it has one), as the compiled loops take them."""
    tree = getattr(checker, "tree", None)
    if tree is None:
        tree = build_tree(checker.boxes)
    return np.ascontiguousarray(checker.boundary, dtype=np.float64), tree


@numba.njit(cache=True, nogil=True)
def point_distance(p, q) -> float:
    """Euclidean distance between two 3-D points (compiled, for the planners' loops)."""
    return math.sqrt((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2)


def _checked_pair(p0, p1) -> tuple[np.ndarray, np.ndarray]:
    a, b = _as_points(p0, "p0"), _as_points(p1, "p1")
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
    boundary, boxes = _geometry(world)
    m = len(np.atleast_2d(np.asarray(p0)))
    if _cached_tree(world) is None and m * len(boxes) <= BRUTE_FORCE_TESTS:
        return segments_free_arrays(boundary, boxes, p0, p1)
    return segments_free_tree(boundary, world_tree(world), p0, p1)


def segment_free(world, a, b) -> bool:
    """Single-segment fast path of ``segments_free``."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    return bool(segment_free_kernel(_geometry(world)[0], world_tree(world), a[0], a[1], a[2], b[0], b[1], b[2]))


def points_free(world, points) -> np.ndarray:
    """(M, 3) points -> (M,) bool: inside the closed boundary and in no closed box."""
    pts = _as_points(points, "points")
    return segments_free(world, pts, pts)


def distance_to_boxes(points, boxes) -> np.ndarray:
    """Euclidean distance (metres) from each of (M, 3) points to the nearest box.

    ``boxes``: (N, 6) array or a ``BoxTree``. 0 inside or on a box; ``inf`` when there are none.
    """
    pts = _as_points(points, "points")
    tree = boxes if isinstance(boxes, BoxTree) else build_tree(boxes)
    out = np.empty(len(pts))
    if len(pts):
        _distance_loop(tree, pts, out)
    return out


class BoxChecker:
    """The collision check a planner is given: boxes inflated by ``clearance`` metres.

    Counts every segment it checks in ``checks``; ``tree`` is the ``BoxTree`` of the inflated
    boxes, built once. Tests may pass any object with the same ``segments_free`` /
    ``segment_free`` / ``boundary`` / ``boxes`` members (a tree is then built from ``boxes``).
    """

    def __init__(self, world, clearance: float = 0.0):
        if not np.isfinite(clearance) or clearance < 0:
            raise ValueError(f"clearance must be a finite number >= 0 m, got {clearance}")
        boundary, blocks = _geometry(world)
        # the free space decides, not the way it is cut into boxes: pieces of one box are one
        boxes = merged_blocks(world) if hasattr(world, "blocks") else blocks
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
            # the map's own tree's split, reused for every clearance (when the boxes are the map's)
            order = None if self._merged else world_tree(self._world).index
            self._shared["tree"] = build_tree(self.boxes, order=order)
        return self._shared["tree"]

    def low_face_orders(self) -> np.ndarray:
        """``planners.astar.low_face_orders`` of the inflated boxes, computed once (shared by copies)."""
        if "orders" not in self._shared:
            from planners.astar import low_face_orders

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
