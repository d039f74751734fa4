"""The taut stage: every bend moved to where the path is locally shortest.

A bend of a shortest path among closed boxes rests on an edge of a box (the boxes being the
map's, inflated by the clearance). Rounds of three steps, each keeping the path free:

1. *attach*: each bend is deleted, or put at the best point of one of the edges of the boxes
   nearest to it (the closed-form minimum of ``|c-a| + |c-b|`` along the edge), whichever is
   shortest and keeps its two segments free;
2. *slide*: with every bend held on its edge, the length is convex in the bends' positions
   along their edges; Gauss-Seidel sweeps of the same closed form solve it, the move is checked
   and, where a moved segment would meet another box, cut back (halving) to what is free;
3. *insert*: the middle of a segment that blocked the slide becomes a bend, for the next round.

With ``homotopy`` every step also checks the triangles it sweeps (``triangle_free``), so the
result is the input deformed continuously in the free space: the same corridor, shortened.

``residual``: the largest first-order length decrease (m per m moved) still available at any
bend, moving it along its edge or off its boxes; 0 at a local optimum.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from planners.collision import BoxChecker, checker_arrays, segment_free_kernel
from planners.geometry.boxtree import nearest_boxes, tree_box, tree_overlapping
from planners.geometry.kernels import edge_t, hits_box, off_axis_distance, point_distance
from planners.geometry.polyline import path_length
from planners.geometry.triangle import triangle_free
from planners.smoothing import EDGE_OFFSET_M  # a bend is put this far outside both faces of its edge

EDGE_TOL_M = 1e-6      # a bend this close outside two faces of a box rests on their edge
NEAR_BOXES = 6         # the boxes nearest to a bend whose edges it may attach to
CHORD_BOXES = 4        # and the boxes (at most) met by the chord between its neighbours
CHORD_STEPS = 12       # steps toward that chord tried for a bend (halving from half-way)
GRAZE_M = 1e-3         # a bend stuck in free space gets a new bend where a segment passes this near an edge
ATTACH_GAIN_M = 1e-9   # an attach must gain this much (the slide fine-tunes a bend on its edge)
SLIDE_SWEEPS = 20000   # Gauss-Seidel sweeps of a slide at most (a sweep is a few ns per bend)


@numba.njit(cache=True, nogil=True)
def _free(boundary, tree, a, b) -> bool:
    return segment_free_kernel(boundary, tree, a[0], a[1], a[2], b[0], b[1], b[2])


@numba.njit(cache=True, nogil=True)
def _face(p, box, d) -> int:
    """-1 / +1: p lies within ``EDGE_TOL_M`` of the box's low / high face plane on axis d (on
    either side of it); 0: neither."""
    if abs(p[d] - box[d]) <= EDGE_TOL_M:
        return -1
    if abs(p[d] - box[d + 3]) <= EDGE_TOL_M:
        return 1
    return 0


@numba.njit(cache=True, nogil=True)
def _boxes_near(a, p, b, tree, scratch, out, counts):
    """Rows of the boxes a bend may attach to: the ``NEAR_BOXES`` nearest to p, then the first
    ``CHORD_BOXES`` the chord a-b meets; into ``out``, their counts into ``counts``."""
    near_d = np.empty(NEAR_BOXES)
    k = nearest_boxes(tree, p, NEAR_BOXES, out, near_d)
    lo = np.empty(3)
    hi = np.empty(3)
    for d in range(3):
        lo[d], hi[d] = min(a[d], b[d]), max(a[d], b[d])
    extra = 0
    for j in range(tree_overlapping(tree, lo, hi, scratch)):
        if extra == CHORD_BOXES:
            break
        r = scratch[j]
        box = tree_box(tree, r)
        if not hits_box(a[0], a[1], a[2], b[0], b[1], b[2], box[0], box[1], box[2], box[3], box[4], box[5]):
            continue
        seen = False
        for q in range(k):
            seen = seen or out[q] == r
        if not seen:
            out[k] = r
            k += 1
            extra += 1
    counts[0], counts[1] = k - extra, k


@numba.njit(cache=True, nogil=True)
def _pair(a, b, e1, e2, axis, w, lo, hi, cand):
    """The best points on two parallel edges (through e1 and e2 along ``axis``, ``w`` apart)
    between a and b, by unfolding, into cand[0] and cand[1]."""
    for d in range(3):
        cand[0, d] = e1[d]
        cand[1, d] = e2[d]
    ra, rb = off_axis_distance(a, e1, axis), off_axis_distance(b, e2, axis)
    span = b[axis] - a[axis]
    total = max(ra + w + rb, 1e-300)
    cand[0, axis] = min(max(a[axis] + span * ra / total, lo), hi)
    cand[1, axis] = min(max(a[axis] + span * (ra + w) / total, lo), hi)


@numba.njit(cache=True, nogil=True)
def _edge_candidates(a, p, b, boundary, tree, rows, k_near, k_rows, cand, count) -> int:
    """Replacements of bend p between a and b, into ``cand`` (K, 2, 3) with ``count`` (K,) points
    each: the best point on each edge of the boxes ``rows[:k_rows]`` on p's side (every edge of
    those from ``k_near`` on), the best pair of points on two parallel edges of one box sharing a
    face (a path round a wall's end), and steps toward the chord a-b (a bend in free space)."""
    k = 0
    ab = 0.0
    for d in range(3):
        ab += (b[d] - a[d]) ** 2
    t = 0.0
    if ab > 0:
        for d in range(3):
            t += (p[d] - a[d]) * (b[d] - a[d]) / ab
    t = min(max(t, 0.0), 1.0)
    f = 0.5
    for _step in range(CHORD_STEPS):
        for d in range(3):
            cand[k, 0, d] = p[d] + f * (a[d] + t * (b[d] - a[d]) - p[d])
        count[k] = 1
        k += 1
        f *= 0.5
    side = np.empty(3)
    far = np.empty(3)
    other = np.empty(3)
    for r in range(k_rows):
        box = tree_box(tree, rows[r])
        for d in range(3):
            hi_side = abs(p[d] - box[d + 3]) < abs(p[d] - box[d])
            side[d] = box[d + 3] + EDGE_OFFSET_M if hi_side else box[d] - EDGE_OFFSET_M
            far[d] = box[d] - EDGE_OFFSET_M if hi_side else box[d + 3] + EDGE_OFFSET_M
        for axis in range(3):
            lo, hi = max(box[axis], boundary[axis]), min(box[axis + 3], boundary[axis + 3])
            if lo > hi:
                continue
            u, v = (axis + 1) % 3, (axis + 2) % 3
            for corner in range(4 if r >= k_near else 1):
                # p's side; for a box the chord meets, all four edges along the axis
                for d in range(3):
                    cand[k, 0, d] = side[d]
                if corner & 1:
                    cand[k, 0, u] = far[u]
                if corner & 2:
                    cand[k, 0, v] = far[v]
                cand[k, 0, axis] = min(max(edge_t(a, b, cand[k, 0], axis, cand[k, 0, axis]), lo), hi)
                count[k] = 1
                k += 1
            for flip in range(3):
                if flip == axis:
                    continue
                for d in range(3):
                    other[d] = side[d]
                other[flip] = far[flip]
                w = abs(side[flip] - far[flip])
                _pair(a, b, side, other, axis, w, lo, hi, cand[k])
                _pair(a, b, other, side, axis, w, lo, hi, cand[k + 1])
                count[k] = count[k + 1] = 2
                k += 2
    return k


@numba.njit(cache=True, nogil=True)
def _replacement_free(boundary, tree, a, p, b, c, count, homotopy, rows) -> bool:
    """Bend p between a and b may become the ``count`` points c: every new segment free and,
    with ``homotopy``, the fan of triangles from p swept on the way."""
    prev = a
    for j in range(count + 1):
        nxt = c[j] if j < count else b
        if not _free(boundary, tree, prev, nxt):
            return False
        prev = nxt
    if homotopy:
        prev = a
        for j in range(count + 1):
            nxt = c[j] if j < count else b
            if not triangle_free(boundary, tree, p, prev, nxt, rows):
                return False
            prev = nxt
    return True


@numba.njit(cache=True, nogil=True)
def _graze(a, b, tree, scratch, g) -> bool:
    """Where segment a-b passes within ``GRAZE_M`` of an edge of a box: that point of the edge
    (set just outside it) into g; False when it passes no edge that close."""
    lo = np.empty(3)
    hi = np.empty(3)
    q = np.empty(3)
    for d in range(3):
        lo[d], hi[d] = min(a[d], b[d]) - GRAZE_M, max(a[d], b[d]) + GRAZE_M
    best = GRAZE_M * GRAZE_M
    found = False
    length = point_distance(a, b)
    for j in range(tree_overlapping(tree, lo, hi, scratch)):
        box = tree_box(tree, scratch[j])
        t0, t1 = 0.0, 1.0
        for _ in range(80):   # the gap to a box is convex along a segment
            m0, m1 = t0 + (t1 - t0) / 3, t1 - (t1 - t0) / 3
            if _gap2_along(a, b, m0, box) <= _gap2_along(a, b, m1, box):
                t1 = m1
            else:
                t0 = m0
        t = 0.5 * (t0 + t1)
        gap = _gap2_along(a, b, t, box)
        if gap > best or min(t, 1.0 - t) * length < GRAZE_M:
            continue   # not at an end: that is a bend already
        outside = 0
        for d in range(3):
            q[d] = a[d] + t * (b[d] - a[d])
            if q[d] < box[d]:
                q[d] = box[d] - EDGE_OFFSET_M
                outside += 1
            elif q[d] > box[d + 3]:
                q[d] = box[d + 3] + EDGE_OFFSET_M
                outside += 1
        if outside >= 2:
            best = gap
            found = True
            for d in range(3):
                g[d] = q[d]
    return found


@numba.njit(cache=True, nogil=True)
def _gap2_along(a, b, t, box) -> float:
    s = 0.0
    for d in range(3):
        x = a[d] + t * (b[d] - a[d])
        g = max(box[d] - x, x - box[d + 3], 0.0)
        s += g * g
    return s


@numba.njit(cache=True, nogil=True)
def _touching(p, tree, near, near_d, up, down):
    """The boxes p touches (within ``EDGE_TOL_M``): their rows in ``near[:count]``; ``up[d]`` /
    ``down[d]`` cleared where one of them blocks a move toward +axis d / -axis d. Returns
    (count, whether p rests on an edge: two faces of one of them)."""
    up[:] = True
    down[:] = True
    touching = 0
    edge = False
    for r in range(nearest_boxes(tree, p, NEAR_BOXES, near, near_d)):
        if near_d[r] > EDGE_TOL_M * EDGE_TOL_M * 3:
            break
        touching += 1
        box = tree_box(tree, near[r])
        faces = 0
        for d in range(3):
            side = _face(p, box, d)
            if side < 0:
                up[d] = False
            elif side > 0:
                down[d] = False
            faces += side != 0
        edge = edge or faces >= 2
    return touching, edge


@numba.njit(cache=True, nogil=True)
def _on_edge(p, tree, near, near_d) -> bool:
    """Bend p rests on an edge (within ``EDGE_TOL_M`` outside two faces of one box)."""
    return _touching(p, tree, near, near_d, np.empty(3, dtype=np.bool_), np.empty(3, dtype=np.bool_))[1]


@numba.njit(cache=True, nogil=True)
def _attach(path, boundary, tree, homotopy, rows):
    """One pass of step 1 over the bends (in order); returns the new path and the checks made."""
    n = path.shape[0]
    out = np.empty((3 * n, 3))
    out[0] = path[0]
    m = 1
    kmax = CHORD_STEPS + (NEAR_BOXES + CHORD_BOXES) * 24
    nk = np.empty(2, dtype=np.int64)
    near = np.empty(NEAR_BOXES, dtype=np.int64)
    near_d = np.empty(NEAR_BOXES)
    g = np.empty((1, 3))
    boxes = np.empty(NEAR_BOXES + CHORD_BOXES, dtype=np.int64)
    cand = np.empty((kmax, 2, 3))
    count = np.empty(kmax, dtype=np.int64)
    cost = np.empty(kmax)
    checks = 0
    for i in range(1, n - 1):
        a, p, b = out[m - 1], path[i], path[i + 1]
        current = point_distance(p, a) + point_distance(p, b)
        # deleting the bend is the shortest change of all (and drops points on a straight line,
        # whose chord round-off may make a hair longer);
        # a bend on an edge stays unless that gains something (else a graze is undone and redone)
        # or it all but repeats the bend before it (two bends slid to one point of an edge)
        chord = point_distance(a, b)
        if (chord < current - ATTACH_GAIN_M or point_distance(a, p) <= ATTACH_GAIN_M
                or (chord <= current + 1e-12 and not _on_edge(p, tree, near, near_d))):
            checks += 1
            if _free(boundary, tree, a, b) and (not homotopy or triangle_free(boundary, tree, a, p, b, rows)):
                continue
        _boxes_near(a, p, b, tree, rows, boxes, nk)
        k = _edge_candidates(a, p, b, boundary, tree, boxes, nk[0], nk[1], cand, count)
        for c in range(k):
            cost[c] = point_distance(cand[c, 0], a) + point_distance(cand[c, count[c] - 1], b)
            if count[c] == 2:
                cost[c] += point_distance(cand[c, 0], cand[c, 1])
        best = -1
        while k > 0:
            c = 0
            for q in range(1, k):
                if cost[q] < cost[c]:
                    c = q
            if not cost[c] < current - ATTACH_GAIN_M:
                break
            cost[c] = np.inf
            checks += count[c] + 1
            if _replacement_free(boundary, tree, a, p, b, cand[c], count[c], homotopy, rows):
                best = c
                break
        if best < 0:
            # stuck in free space: a segment grazes an edge on the way; that point becomes a bend
            if not _on_edge(p, tree, near, near_d):
                if _graze(a, p, tree, rows, g[0]) and _replacement_free(boundary, tree, a, p, p, g, 1, homotopy, rows):
                    out[m] = g[0]
                    m += 1
                    checks += 2
                if _graze(p, b, tree, rows, g[0]) and _replacement_free(boundary, tree, p, p, b, g, 1, homotopy, rows):
                    out[m] = p
                    m += 1
                    p = g[0]
                    checks += 2
            out[m] = p
            m += 1
        else:
            for j in range(count[best]):
                out[m] = cand[best, j]
                m += 1
    out[m] = path[n - 1]
    return out[:m + 1].copy(), checks


@numba.njit(cache=True, nogil=True)
def _support(path, i, tree, near, near_d, base) -> int:
    """The edge bend i rests on: its axis (-1: none), with ``base`` set to the bend's fixed
    coordinates and ``base[3:5]`` to the edge's range along the axis.

    Where it rests on several (the corner of a box, or edges of two boxes meeting), the edge
    along which the minimum gains most in a direction no touching box blocks."""
    p, a, b = path[i], path[i - 1], path[i + 1]
    up = np.empty(3, dtype=np.bool_)     # moves toward +axis / -axis not blocked by a touching box
    down = np.empty(3, dtype=np.bool_)
    touching = _touching(p, tree, near, near_d, up, down)[0]
    current = point_distance(p, a) + point_distance(p, b)
    q = p.copy()
    axis = -1
    own = -1
    best = -np.inf
    for r in range(touching):
        box = tree_box(tree, near[r])
        faces = 0
        free_axis = 0
        for d in range(3):
            if _face(p, box, d) != 0:
                faces += 1
            else:
                free_axis = d
        if faces < 2:
            continue
        for d in range(3):
            if faces == 2 and d != free_axis:
                continue
            t = min(max(edge_t(a, b, p, d, p[d]), box[d]), box[d + 3])
            blocked = (t > p[d] and not up[d]) or (t < p[d] and not down[d])
            q[d] = t
            gain = current - point_distance(q, a) - point_distance(q, b) - (np.inf if blocked else 0.0)
            q[d] = p[d]
            if axis < 0 or gain > best:
                best, axis, own = gain, d, r
                base[3], base[4] = box[d], box[d + 3]
    for d in range(3):
        base[d] = p[d]
    for r in range(touching if axis >= 0 else 0):
        if r == own:
            continue
        # another box whose face the bend touches across its edge's axis ends the edge there
        box = tree_box(tree, near[r])
        side = _face(p, box, axis)
        if side < 0:
            base[4] = min(base[4], box[axis] - EDGE_OFFSET_M)
        elif side > 0:
            base[3] = max(base[3], box[axis + 3] + EDGE_OFFSET_M)
    if axis >= 0 and base[3] > base[4]:
        return -1
    return axis


@numba.njit(cache=True, nogil=True)
def _moved_free(boundary, tree, old, new, homotopy, rows) -> np.ndarray:
    """Per segment: free after the move (checked only where an end moved), with ``homotopy`` the
    strip swept between old and new free too."""
    n = old.shape[0]
    ok = np.ones(n - 1, dtype=np.bool_)
    for i in range(n - 1):
        moved = False
        for d in range(3):
            if old[i, d] != new[i, d] or old[i + 1, d] != new[i + 1, d]:
                moved = True
        if not moved:
            continue
        if not _free(boundary, tree, new[i], new[i + 1]):
            ok[i] = False
        elif homotopy and not (triangle_free(boundary, tree, old[i], old[i + 1], new[i + 1], rows)
                               and triangle_free(boundary, tree, old[i], new[i + 1], new[i], rows)):
            ok[i] = False
    return ok


@numba.njit(cache=True, nogil=True)
def _slide(path, boundary, tree, homotopy, rows):
    """Steps 2 and 3: returns the new path and the segments checked."""
    n = path.shape[0]
    near = np.empty(NEAR_BOXES, dtype=np.int64)
    near_d = np.empty(NEAR_BOXES)
    axes = np.full(n, -1, dtype=np.int64)
    ranges = np.empty((n, 2))
    base = np.empty(5)
    for i in range(1, n - 1):
        axes[i] = _support(path, i, tree, near, near_d, base)
        ranges[i, 0] = max(base[3], boundary[axes[i]]) if axes[i] >= 0 else 0.0
        ranges[i, 1] = min(base[4], boundary[axes[i] + 3]) if axes[i] >= 0 else 0.0
    new = path.copy()
    for _sweep in range(SLIDE_SWEEPS):
        moved = 0.0
        for i in range(1, n - 1):
            ax = axes[i]
            if ax < 0:
                continue
            t = min(max(edge_t(new[i - 1], new[i + 1], new[i], ax, new[i, ax]), ranges[i, 0]), ranges[i, 1])
            moved = max(moved, abs(t - new[i, ax]))
            new[i, ax] = t
        if moved <= 1e-13:
            break
    checks = 0
    f = 1.0
    trial = new.copy()
    blocked = np.zeros(n - 1, dtype=np.bool_)
    for halving in range(30):
        ok = _moved_free(boundary, tree, path, trial, homotopy, rows)
        checks += n - 1
        if ok.all():
            break
        if halving == 0:
            blocked = ~ok
        f *= 0.5
        for i in range(n):
            for d in range(3):
                trial[i, d] = path[i, d] + f * (new[i, d] - path[i, d])
    else:
        trial = path.copy()
    if f == 1.0:
        return trial, checks
    # step 3: a bend in the middle of each segment that blocked the full move
    extra = 0
    for i in range(n - 1):
        extra += blocked[i]
    out = np.empty((n + extra, 3))
    m = 0
    for i in range(n):
        out[m] = trial[i]
        m += 1
        if i < n - 1 and blocked[i]:
            for d in range(3):
                out[m, d] = 0.5 * (trial[i, d] + trial[i + 1, d])
            m += 1
    return out, checks


@numba.njit(cache=True, nogil=True)
def taut_round(path, boundary, tree, homotopy, rows):
    """One round of attach and slide; returns (path, segments and triangles checked)."""
    path, c1 = _attach(path, boundary, tree, homotopy, rows)
    path, c2 = _slide(path, boundary, tree, homotopy, rows)
    return _dedupe(path), c1 + c2


@numba.njit(cache=True, nogil=True)
def _dedupe(path):
    """``path`` without bends that repeat the point before them (a zero-length segment)."""
    n = path.shape[0]
    keep = np.ones(n, dtype=np.bool_)
    last = 0
    for i in range(1, n - 1):
        if point_distance(path[i], path[last]) == 0.0:
            keep[i] = False
        else:
            last = i
    if n > 2 and point_distance(path[n - 1], path[last]) == 0.0 and last > 0:
        keep[last] = False
    return path[keep].copy()


@numba.njit(cache=True, nogil=True)
def taut_residual(path, tree):
    """(bends resting on an edge, the largest first-order decrease of length per metre moved at
    any bend); the decrease counts moves along the bend's edge and off its boxes."""
    n = path.shape[0]
    near = np.empty(NEAR_BOXES, dtype=np.int64)
    near_d = np.empty(NEAR_BOXES)
    on_edges = 0
    worst = 0.0
    q = np.empty(3)
    up = np.empty(3, dtype=np.bool_)    # moves toward +axis / -axis allowed
    down = np.empty(3, dtype=np.bool_)
    for i in range(1, n - 1):
        p = path[i]
        da, db = point_distance(path[i - 1], p), point_distance(path[i + 1], p)
        for d in range(3):
            q[d] = (path[i - 1, d] - p[d]) / max(da, 1e-300) + (path[i + 1, d] - p[d]) / max(db, 1e-300)
        edge = _touching(p, tree, near, near_d, up, down)[1]
        on_edges += edge
        r2 = 0.0
        for d in range(3):
            if (q[d] > 0 and up[d]) or (q[d] < 0 and down[d]):
                r2 += q[d] * q[d]
        worst = max(worst, math.sqrt(r2))
    return on_edges, worst


def tighten(path: np.ndarray, checker, deadline=None, homotopy: bool = False, max_rounds: int = 50,
            tolerance: float = 1e-12) -> tuple[np.ndarray, dict]:
    """``path`` (N, 3), free for ``checker``, made taut; returns it with its statistics:
    ``length_before_m``, ``length_after_m``, ``rounds``, ``checks``, ``bends_on_edges``,
    ``residual`` (see the module's docstring) and ``cut_short`` (the deadline ended it).

    Rounds stop when two in a row shorten the path by less than ``tolerance`` of its length and
    add no bend; the deadline is checked between rounds and the path held is always free.
    """
    boundary, tree = checker_arrays(checker)
    path = np.ascontiguousarray(path, dtype=float).reshape(-1, 3)
    rows = np.empty(max(len(tree.boxes), 1), dtype=np.int64)
    before = length = path_length(path)
    checks = rounds = quiet = 0
    cut_short = False
    while rounds < max_rounds and len(path) > 2:
        if deadline is not None and deadline.expired():
            cut_short = True
            break
        n = len(path)
        path, more = taut_round(path, boundary, tree, homotopy, rows)
        checks += int(more)
        rounds += 1
        previous, length = length, path_length(path)
        # an attach after a slide may still delete a bend: stop after two rounds without gain
        quiet = quiet + 1 if previous - length <= tolerance * previous and len(path) <= n else 0
        if quiet == 2:
            break
    on_edges, residual = taut_residual(path, tree)
    checker.checks += checks
    return path, {"length_before_m": before, "length_after_m": length, "rounds": rounds, "checks": checks,
                  "bends_on_edges": int(on_edges), "residual": float(residual), "cut_short": cut_short}


def shorten_path(world, path: np.ndarray, clearance: float = 0.0, deadline=None,
                 max_rounds: int = 200) -> tuple[np.ndarray, dict]:
    """Someone's free path (N, 3), taut in its own corridor: deformed continuously in the space
    free at ``clearance`` (m; every step's swept triangles checked), ends fixed. Returns the
    path and ``tighten``'s statistics; the input must be free at ``clearance`` (not checked here)."""
    checker = BoxChecker(world, clearance)
    return tighten(path, checker, deadline=deadline, homotopy=True, max_rounds=max_rounds)
