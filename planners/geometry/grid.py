"""A uniform grid over a box tree's boxes, for short segments (``boxtree.build_tree`` packs it).

Cells are sized for about ``GRID_BOXES_PER_CELL`` boxes each (by the boxes' bounding volume), at
most about 4N cells; a box spanning more than ``GRID_MAX_SPAN`` cells is kept apart ("large"),
and with more large boxes than ``GRID_MAX_LARGE`` no grid is built. A query whose bounding box
covers at most ``GRID_QUERY_CELLS`` cells holding at most ``GRID_MAX_TESTS`` boxes is answered
from the grid, any other by the tree walk.
"""
from __future__ import annotations

import numba
import numpy as np

from planners.geometry.kernels import ROUNDING_GUARD_M

GRID_MIN_BOXES = 256      # below this the tree alone is as fast
GRID_BOXES_PER_CELL = 2.0  # target occupancy that sizes the cells
GRID_MAX_SPAN = 64        # a box overlapping more cells than this is not registered ("large")
GRID_MAX_LARGE = 64       # ... and with more large boxes than this the grid is not used
GRID_QUERY_CELLS = 8      # segments whose bounding box covers more cells use the tree
GRID_MAX_TESTS = 24       # ... and so do those whose cells hold more boxes than this (clustered worlds)


@numba.njit(cache=True, nogil=True)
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
    ``hits_box`` grows them (rows spanning more than ``max_span`` cells are returned apart)."""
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

