"""Path post-processing shared by every planner: shortcutting, then continuous refinement.

Every segment a step proposes is checked exactly (``planners.collision``, the checker's
``boundary`` and ``boxes``) before it is kept, so a smoothed path is exactly as valid as the
path it came from. The loops are compiled with numba: smoothing a Bi-RRT path takes well under
a millisecond on the seed maps, so it does not decide which planner is faster.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from planners.collision import checker_arrays, segment_free_kernel
from planners.geometry.boxtree import nearest_boxes, tree_box
from planners.geometry.kernels import edge_t, point_distance
from planners.problem import Deadline, Stats, check_number

# Sub-spaces a bend point may slide in: all of R^3, a face plane, or along an edge line.
_MASKS = np.array([[1, 1, 1], [0, 1, 1], [1, 0, 1], [1, 1, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
EDGE_OFFSET_M = 1e-7   # how far outside a box edge a bend point is put (the boxes are closed)
EDGE_BOXES = 2         # nearest boxes whose edges are tried for each bend point


@dataclass(frozen=True)
class SmoothingParams:
    """``enabled``: run at all; ``max_sweeps``: refinement sweeps over all bend points;
    ``tolerance``: a refinement stops when a sweep shortens the path by less than this fraction;
    ``steps``: step sizes tried per move (halving from the distance to the chord);
    ``max_rounds`` / ``round_tolerance``: subdivide-refine-shortcut rounds, stopped when a round
    gains less than this fraction of the length (the time limit is checked between rounds);
    ``taut``: then the taut stage (``planners.taut``), at most ``taut_rounds`` rounds."""

    enabled: bool = True
    max_sweeps: int = 50
    tolerance: float = 1e-5
    steps: int = 10
    max_rounds: int = 10
    round_tolerance: float = 1e-4
    taut: bool = True
    taut_rounds: int = 50

    def __post_init__(self) -> None:
        for name in ("max_sweeps", "steps", "max_rounds", "taut_rounds"):
            check_number(getattr(self, name), f"smoothing {name}", minimum=1, integer=True)
        for name in ("tolerance", "round_tolerance"):
            check_number(getattr(self, name), f"smoothing {name}", minimum=0)


# The Bi-RRT default: 3 sweeps, 3 step sizes, up to four rounds (two left flappy_bird's p90 at
# 1.054). On Bi-RRT paths in the seed maps it costs a fraction of a millisecond against 3-15 ms
# for the thorough default, for paths 0-3 % longer.
QUICK_SMOOTHING = SmoothingParams(max_sweeps=3, steps=3, max_rounds=4)


# ----------------------------------------------------------------------------------------
# compiled kernels; each returns the number of segments it checked


@numba.njit(cache=True, nogil=True)
def _free(boundary, tree, a, b) -> bool:
    return segment_free_kernel(boundary, tree, a[0], a[1], a[2], b[0], b[1], b[2])


@numba.njit(cache=True, nogil=True)
def _shortcut_kernel(path, boundary, tree):
    """Greedy string pulling: from each kept point jump to the farthest point visible from it."""
    n = path.shape[0]
    keep = np.empty(n, dtype=np.int64)
    keep[0] = 0
    kept = 1
    checks = 0
    i = 0
    while i < n - 1:
        j = n - 1
        while j > i + 1:
            checks += 1
            if _free(boundary, tree, path[i], path[j]):
                break
            j -= 1
        # the next point is always reachable: it was a valid segment of the input path
        keep[kept] = j
        kept += 1
        i = j
    return path[keep[:kept]].copy(), checks


@numba.njit(cache=True, nogil=True)
def _within(path, i, j, tol) -> bool:
    """Every vertex strictly between i and j lies within ``tol`` m of the chord path[i]-path[j]."""
    d = path[j] - path[i]
    dd = d @ d
    for k in range(i + 1, j):
        w = path[k] - path[i]
        t = 0.0 if dd == 0.0 else min(max((w @ d) / dd, 0.0), 1.0)
        e = w - t * d
        if e @ e > tol * tol:
            return False
    return True


@numba.njit(cache=True, nogil=True)
def _chord_ok(path, boundary, tree, i, j, tol) -> bool:
    """The chord path[i]-path[j] passes within ``tol`` of the vertices between and is free."""
    return _within(path, i, j, tol) and _free(boundary, tree, path[i], path[j])


@numba.njit(cache=True, nogil=True)
def _coarsen_kernel(path, boundary, tree, tol, fixed):
    """Greedy chords: from each kept vertex to a far one (galloping, then bisecting) whose chord
    is free and passes within ``tol`` of every vertex it skips; ``fixed`` vertices are never
    skipped. O(w log w) per chord of w vertices."""
    n = path.shape[0]
    keep = np.empty(n, dtype=np.int64)
    keep[0] = 0
    kept = 1
    i = 0
    while i < n - 1:
        stop = i + 1
        while stop < n - 1 and not fixed[stop]:
            stop += 1                   # the farthest a chord from i may reach
        good, step = i + 1, 1
        bad = stop + 1
        while good + step <= stop:      # gallop: i+2, i+3, i+5, i+9, ...
            j = good + step
            if _chord_ok(path, boundary, tree, i, j, tol):
                good = j
                step *= 2
            else:
                bad = j
                break
        while bad - good > 1:           # bisect between the last good and the first bad chord
            j = (good + bad) // 2
            if _chord_ok(path, boundary, tree, i, j, tol):
                good = j
            else:
                bad = j
        keep[kept] = good
        kept += 1
        i = good
    return keep[:kept].copy()


def coarsen(path: np.ndarray, boundary: np.ndarray, tree, tol_m: float,
            fixed: np.ndarray | None = None) -> np.ndarray:
    """Indices (ascending, first and last included) of the vertices of ``path`` (K, 3) that a
    coarser polyline keeps: each of its chords is free (inside ``boundary``, touching no box of
    ``tree``) and passes within ``tol_m`` m of every vertex it skips; vertices where ``fixed``
    (K,) is true are kept. A dense polyline along a smooth curve becomes chords of that
    sagitta; a shortest path's bends (each hugging a box) all stay."""
    path = np.ascontiguousarray(path, dtype=np.float64).reshape(-1, 3)
    if len(path) < 3 or tol_m <= 0:
        return np.arange(len(path))
    flags = np.zeros(len(path), dtype=np.bool_) if fixed is None else np.ascontiguousarray(fixed, dtype=np.bool_)
    return _coarsen_kernel(path, np.ascontiguousarray(boundary, dtype=np.float64), tree, float(tol_m), flags)


@numba.njit(cache=True, nogil=True)
def _subdivide_kernel(path, boundary, tree):
    """Insert every segment's midpoint where both halves are free (a rounded midpoint is not
    exactly on its segment, so a half of a segment that grazed a box may touch it)."""
    n = path.shape[0]
    out = np.empty((2 * n - 1, 3))
    out[0] = path[0]
    m = 1
    mid = np.empty(3)
    for i in range(n - 1):
        for d in range(3):
            mid[d] = 0.5 * (path[i, d] + path[i + 1, d])
        if _free(boundary, tree, path[i], mid) and _free(boundary, tree, mid, path[i + 1]):
            out[m] = mid
            m += 1
        out[m] = path[i + 1]
        m += 1
    return out[:m].copy(), 2 * (n - 1)


@numba.njit(cache=True, nogil=True)
def _length(path) -> float:
    total = 0.0
    for i in range(path.shape[0] - 1):
        total += point_distance(path[i], path[i + 1])
    return total


@numba.njit(cache=True, nogil=True)
def _candidates(a, p, b, tree, masks, steps, out):
    """Fill ``out`` with moves of bend point p between neighbours a and b; returns how many.

    Toward the chord a-b, and down the gradient of |p-a| + |p-b| restricted to each sub-space of
    ``masks``, each at ``steps`` halving step sizes from the distance to the chord; then the
    exact optima on the axis-parallel edges of the ``EDGE_BOXES`` boxes nearest to p.
    """
    ab0, ab1, ab2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    denom = max(ab0 * ab0 + ab1 * ab1 + ab2 * ab2, 1e-300)
    t = min(max(((p[0] - a[0]) * ab0 + (p[1] - a[1]) * ab1 + (p[2] - a[2]) * ab2) / denom, 0.0), 1.0)
    c0, c1, c2 = a[0] + t * ab0 - p[0], a[1] + t * ab1 - p[1], a[2] + t * ab2 - p[2]
    reach = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    da, db = point_distance(p, a), point_distance(p, b)
    g0 = g1 = g2 = 0.0
    if da > 0:
        g0 -= (p[0] - a[0]) / da
        g1 -= (p[1] - a[1]) / da
        g2 -= (p[2] - a[2]) / da
    if db > 0:
        g0 -= (p[0] - b[0]) / db
        g1 -= (p[1] - b[1]) / db
        g2 -= (p[2] - b[2]) / db
    k = 0
    for m in range(masks.shape[0] + 1):
        if m == 0:
            d0, d1, d2 = c0, c1, c2
        else:
            d0, d1, d2 = g0 * masks[m - 1, 0], g1 * masks[m - 1, 1], g2 * masks[m - 1, 2]
            norm = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if norm == 0:
                continue
            s = reach / norm
            d0, d1, d2 = d0 * s, d1 * s, d2 * s
        f = 1.0
        for _s in range(steps):
            out[k, 0] = p[0] + f * d0
            out[k, 1] = p[1] + f * d1
            out[k, 2] = p[2] + f * d2
            k += 1
            f *= 0.5
    # the EDGE_BOXES boxes nearest to p
    near = np.empty(EDGE_BOXES, dtype=np.int64)
    near_d = np.empty(EDGE_BOXES)
    side = np.empty(3)
    sign = np.empty(3)
    for r in range(nearest_boxes(tree, p, EDGE_BOXES, near, near_d)):
        box = tree_box(tree, near[r])
        for d in range(3):
            use_hi = abs(p[d] - box[d + 3]) < abs(p[d] - box[d])
            side[d] = box[d + 3] if use_hi else box[d]
            sign[d] = 1.0 if use_hi else -1.0
        for axis in range(3):
            tt = edge_t(a, b, side, axis, p[axis])   # the best point of the edge along ``axis``
            for d in range(3):
                if d == axis:
                    out[k, d] = min(max(tt, box[d]), box[d + 3])
                else:
                    out[k, d] = side[d] + sign[d] * EDGE_OFFSET_M
            k += 1
    return k


@numba.njit(cache=True, nogil=True)
def _refine_kernel(path, boundary, tree, masks, max_sweeps, tolerance, steps):
    """Slide bend points (in order, Gauss-Seidel) to shorten the path.

    Each point takes the shortest of its candidate positions whose two adjacent segments are
    free; candidates are checked cheapest first, so most points need only a few checks.
    Stops after ``max_sweeps`` or when a sweep gains less than ``tolerance`` of the length.
    """
    path = path.copy()
    n = path.shape[0]
    kmax = (masks.shape[0] + 1) * steps + 3 * EDGE_BOXES
    cand = np.empty((kmax, 3))
    cost = np.empty(kmax)
    checks = 0
    # A point whose neighbours and itself did not move since its last visit would make the
    # same choice again: skip it (same result, fewer checks).
    dirty = np.ones(n, dtype=np.bool_)
    for _sweep in range(max_sweeps):
        before = _length(path)
        for i in range(1, n - 1):
            if not dirty[i]:
                continue
            dirty[i] = False
            a, p, b = path[i - 1], path[i], path[i + 1]
            current = point_distance(p, a) + point_distance(p, b)
            k = _candidates(a, p, b, tree, masks, steps, cand)
            for c in range(k):
                cost[c] = point_distance(cand[c], a) + point_distance(cand[c], b)
            while True:
                # cheapest candidate not tried yet (usually found within a few picks)
                c = 0
                for q in range(1, k):
                    if cost[q] < cost[c]:
                        c = q
                if not cost[c] < current:
                    break
                cost[c] = np.inf
                checks += 1
                if not _free(boundary, tree, a, cand[c]):
                    continue
                checks += 1
                if _free(boundary, tree, cand[c], b):
                    path[i] = cand[c]
                    dirty[i - 1] = dirty[i] = dirty[i + 1] = True
                    break
        after = _length(path)
        if before - after <= tolerance * max(after, 1e-12):
            break
    return path, checks


@numba.njit(cache=True, nogil=True)
def _round_kernel(path, boundary, tree, masks, max_sweeps, tolerance, steps):
    """One smoothing round: subdivide, refine, shortcut."""
    path, c1 = _subdivide_kernel(path, boundary, tree)
    path, c2 = _refine_kernel(path, boundary, tree, masks, max_sweeps, tolerance, steps)
    path, c3 = _shortcut_kernel(path, boundary, tree)
    return path, c1 + c2 + c3


def smooth_path(path: np.ndarray, checker, params: SmoothingParams = SmoothingParams(),
                deadline: Deadline | None = None, stats: Stats | None = None) -> np.ndarray:
    """Shortcut, then rounds of subdivide-refine-shortcut; returns the smoothed path and fills
    the smoothing fields of ``stats`` (lengths in metres).

    The deadline is checked between rounds; a round on a seed-map path takes milliseconds.
    """
    stats = stats if stats is not None else Stats()
    path = np.ascontiguousarray(path, dtype=float).reshape(-1, 3)
    stats.raw_length = _length(path)
    stats.raw_vertices = int(len(path))
    rounds = 0
    stats.smoothing_cut_short = False
    if params.enabled and len(path) > 2 and deadline is not None and deadline.expired():
        stats.smoothing_cut_short = True
    elif params.enabled and len(path) > 2:
        boundary, tree = checker_arrays(checker)
        path, checks = _shortcut_kernel(path, boundary, tree)
        length = stats.shortcut_length = _length(path)
        for rounds in range(1, params.max_rounds + 1):
            if deadline is not None and deadline.expired():
                stats.smoothing_cut_short = True
                rounds -= 1
                break
            path, more = _round_kernel(path, boundary, tree, _MASKS, params.max_sweeps, params.tolerance,
                                       params.steps)
            checks += more
            before, length = length, _length(path)
            if before - length <= params.round_tolerance * before:
                break
        checker.checks += int(checks)
    stats.smoothing_rounds = rounds
    stats.final_length = _length(path)
    stats.final_vertices = int(len(path))
    return path
