"""Exact segment-versus-box verdicts on the float64 numbers, for validating anyone's path.

``planners.collision`` is the planners' fast check: it grows every box by a 1e-9 m guard so
that round-off can only block. A validator must not even do that: its verdict is exact for the
numbers it is given (a map's ``3.1`` is the double nearest 3.1, a path's coordinates are the
doubles it holds), with no guard at all. It works as robust geometric predicates do:

1. A floating-point slab test on the box shrunk and on the box grown by a margin ``g`` far
   above any round-off (``MARGIN_REL`` times the largest coordinate involved, at least
   ``MARGIN_REL`` m). Each computed slab bound then lies inside the true bound of the grown
   box and outside that of the shrunk one, so "the shrunk box is hit" proves a hit and "the
   grown box is missed" proves a miss.
2. The few pairs left, those within about ``g`` of touching, are decided in exact rational
   arithmetic (``fractions.Fraction``) on the same doubles.

Boxes and the boundary are closed: touching a face, an edge or a corner is a collision. A box
inflated by a clearance ``c`` is [lo - c, hi + c] in exact real numbers (not rounded).

``analyse_path`` gives every segment its verdict, the first box it meets (smallest entry
parameter t; ties to the lower box index), the entry point, the depth (the largest distance of
the segment inside that box), and its clearance (Euclidean distance to the nearest box).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numba
import numpy as np

from planners.geometry.boxtree import BoxTree, distance_to_boxes, overlapping_rows, tree_box, tree_overlapping
from planners.geometry.polyline import norms, path_length
from planners.geometry.world import world_tree

MARGIN_REL = 2.0 ** -20   # ~1e-6: the float filter's margin, relative to the coordinates' size
SQRT3 = math.sqrt(3.0)


def _slab(a: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Float slab test of one segment a + t d, t in [0, 1], against K boxes lo..hi (K, 3):
    (tmin, tmax) (K,), a miss where tmin > tmax. Axes with d == 0 compare exactly."""
    k = len(lo)
    with np.errstate(over="ignore"):   # |t| beyond 1e308 overflows to inf of the right sign: still right
        return _slab_loop(a, d, lo, hi, k)


def _slab_loop(a, d, lo, hi, k):
    tmin = np.zeros(k)
    tmax = np.ones(k)
    for i in range(3):
        if d[i] == 0.0:
            out = (a[i] < lo[:, i]) | (a[i] > hi[:, i])
            tmin[out], tmax[out] = 1.0, 0.0
            continue
        t0 = (lo[:, i] - a[i]) / d[i]
        t1 = (hi[:, i] - a[i]) / d[i]
        tmin = np.maximum(tmin, np.minimum(t0, t1))
        tmax = np.minimum(tmax, np.maximum(t0, t1))
    return tmin, tmax


def exact_interval(a, b, lo, hi, grow: float = 0.0) -> tuple[Fraction, Fraction] | None:
    """The exact parameter interval [t_in, t_out] of segment a-b (t in [0, 1]) inside the closed
    box lo..hi grown by ``grow`` (all doubles, taken exactly), or None when they do not meet."""
    g = Fraction(float(grow))
    tmin, tmax = Fraction(0), Fraction(1)
    for i in range(3):
        ai, bi = Fraction(float(a[i])), Fraction(float(b[i]))
        l, h = Fraction(float(lo[i])) - g, Fraction(float(hi[i])) + g
        d = bi - ai
        if d == 0:
            if ai < l or ai > h:
                return None
            continue
        t0, t1 = (l - ai) / d, (h - ai) / d
        if t0 > t1:
            t0, t1 = t1, t0
        tmin, tmax = max(tmin, t0), min(tmax, t1)
        if tmin > tmax:
            return None
    return tmin, tmax


def margin(*arrays) -> float:
    """The float filter's margin for these coordinates (metres)."""
    size = 1.0
    for x in arrays:
        if np.size(x):
            size = max(size, float(np.abs(x).max()))
    return MARGIN_REL * size


def hits(a: np.ndarray, b: np.ndarray, boxes: np.ndarray, grow: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Exact: does segment a-b touch each closed box of ``boxes`` (K, 6) grown by ``grow``?

    Returns (hit (K,) bool, entry t (K,) float: the first parameter inside the box, NaN where
    it misses; exact for the pairs decided in rational arithmetic, else the float slab's)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    lo, hi = boxes[:, :3] - grow, boxes[:, 3:] + grow
    g = margin(a, b, boxes, grow)
    d = b - a
    t_in, _ = _slab(a, d, lo, hi)
    sure_in = _slab(a, d, lo + g, hi - g)
    sure_in = (sure_in[0] <= sure_in[1]) & np.all(hi - lo > 2 * g, axis=1)
    wide = _slab(a, d, lo - g, hi + g)
    maybe = (wide[0] <= wide[1]) & ~sure_in
    hit = sure_in.copy()
    entry = np.where(sure_in, np.clip(t_in, 0.0, 1.0), np.nan)
    for k in np.flatnonzero(maybe):
        iv = exact_interval(a, b, boxes[k, :3], boxes[k, 3:], grow)
        if iv is not None:
            hit[k] = True
            entry[k] = float(iv[0])
    return hit, entry


def depth(a: np.ndarray, b: np.ndarray, box: np.ndarray, t_in: float, grow: float = 0.0) -> float:
    """The largest distance (m) from the surface of ``box`` (grown by ``grow``) of any point of
    segment a-b inside it (0 when it only touches): the maximum of a concave piecewise-linear
    function of t, found among its breakpoints."""
    a, b, box = (np.asarray(x, dtype=np.float64) for x in (a, b, box))
    lo, hi = box[:3] - grow, box[3:] + grow
    d = b - a
    iv = _slab(a, d, lo[None], hi[None])
    t0, t1 = max(0.0, min(t_in, float(iv[0][0]))), min(1.0, max(float(iv[1][0]), t_in))
    # the six face distances are affine in t: c + s t
    c = np.concatenate([a - lo, hi - a])
    s = np.concatenate([d, -d])
    ts = [t0, t1]
    for i in range(6):
        for j in range(i + 1, 6):
            if s[i] != s[j]:
                t = (c[j] - c[i]) / (s[i] - s[j])
                if t0 < t < t1:
                    ts.append(t)
    ts = np.array(ts)
    inner = np.min(c[None, :] + s[None, :] * ts[:, None], axis=1)
    return float(max(0.0, inner.max()))


@numba.njit(cache=True, nogil=True)
def _gap2_at(a, d, t, lo, hi) -> float:
    """Squared distance from a + t d to the box lo..hi."""
    g = 0.0
    for i in range(3):
        x = a[i] + t * d[i]
        e = max(lo[i] - x, x - hi[i], 0.0)
        g += e * e
    return g


@numba.njit(cache=True, nogil=True)
def _distances(a, b, boxes, out):
    d = b - a
    ts = np.empty(8)
    for k in range(boxes.shape[0]):
        lo, hi = boxes[k, :3], boxes[k, 3:]
        n = 2
        ts[0], ts[1] = 0.0, 1.0
        for i in range(3):
            if d[i] != 0.0:
                for f in (lo[i], hi[i]):
                    t = (f - a[i]) / d[i]
                    if 0.0 < t < 1.0:
                        ts[n] = t
                        n += 1
        ts[:n].sort()
        best = min(_gap2_at(a, d, 0.0, lo, hi), _gap2_at(a, d, 1.0, lo, hi))
        for j in range(n - 1):
            t0, t1 = ts[j], ts[j + 1]
            mid = 0.5 * (t0 + t1)
            num, den = 0.0, 0.0
            for i in range(3):   # on this piece gap_i = c + s t, s = -d_i below the box, +d_i above, 0 inside
                x = a[i] + mid * d[i]
                if x < lo[i]:
                    num += (lo[i] - a[i]) * -d[i]
                    den += d[i] * d[i]
                elif x > hi[i]:
                    num += (a[i] - hi[i]) * d[i]
                    den += d[i] * d[i]
            t = min(max(-num / den, t0), t1) if den > 0.0 else mid
            best = min(best, _gap2_at(a, d, t, lo, hi), _gap2_at(a, d, t1, lo, hi))
        out[k] = math.sqrt(best)


def segment_box_distance(a: np.ndarray, b: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Euclidean distance (m) of segment a-b to each box (K, 6); 0 where it touches.

    The squared distance is convex and piecewise quadratic in t, with breaks where the point
    crosses a face plane: its minimum is at a break, an end, or a piece's stationary point."""
    boxes = np.ascontiguousarray(boxes, dtype=np.float64).reshape(-1, 6)
    out = np.empty(len(boxes))
    if len(boxes):
        _distances(np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64), boxes, out)
    return out


def boxes_near(tree: BoxTree, lo, hi) -> np.ndarray:
    """Original indices of the boxes of ``tree`` whose closed bounds meet the box lo..hi."""
    idx = tree.index[overlapping_rows(tree, lo, hi)]
    return np.sort(idx[idx >= 0])


@dataclass(slots=True)   # one per segment: 100,000 of them take 10 MB, not 50
class SegmentVerdict:
    """One segment's exact verdict (lengths in metres; ``block`` an index into the map's blocks)."""

    index: int
    free: bool
    clearance_m: float                 # distance to the nearest (not inflated) box; inf with none
    block: int | None = None           # the first box met (inflated by the clearance)
    entry_t: float | None = None       # parameter along the segment where it enters that box
    entry_point: list | None = None
    depth_m: float | None = None       # deepest point inside the inflated box
    penetration_m: float | None = None  # ... and inside the box itself (0: only its clearance zone)


@numba.njit(cache=True, nogil=True)
def _nearest_in_reach(tree, path, reach, rows, nearest, size):
    """Per segment i of ``path``: the smallest exact distance (m) to a box of ``tree`` whose
    bounds meet the segment's bounds grown by ``reach[i]`` (inf with none), and the largest
    |coordinate| of those boxes (0 with none); what ``analyse_path`` needs to call a segment far
    from every box, compiled (a Python loop costs ~40 us a segment)."""
    one = np.empty(1)
    lo = np.empty(3)
    hi = np.empty(3)
    for i in range(path.shape[0] - 1):
        a, b = path[i], path[i + 1]
        for d in range(3):
            lo[d] = min(a[d], b[d]) - reach[i]
            hi[d] = max(a[d], b[d]) + reach[i]
        found = tree_overlapping(tree, lo, hi, rows)
        best, big = np.inf, 0.0
        for q in range(found):
            box = tree_box(tree, rows[q])
            _distances(a, b, box.reshape(1, 6), one)
            best = min(best, one[0])
            for d in range(6):
                big = max(big, abs(box[d]))
        nearest[i], size[i] = best, big


def analyse_path(world_map, path: np.ndarray, clearance: float = 0.0) -> list[SegmentVerdict]:
    """Exact verdict for every segment of ``path`` (K, 3) against the map's boxes inflated by
    ``clearance`` (m). A single point is analysed as one zero-length segment. The boundary is
    not part of this verdict (see ``outside_boundary``)."""
    path = np.asarray(path, dtype=np.float64).reshape(-1, 3)
    if len(path) == 1:
        path = np.vstack([path, path])
    blocks = np.asarray(world_map.blocks, dtype=np.float64).reshape(-1, 6)
    tree = world_tree(world_map)
    if not len(blocks):
        return [SegmentVerdict(i, True, float("inf")) for i in range(len(path) - 1)]
    out = []
    near0 = distance_to_boxes(path, tree)
    ends = np.abs(path).max(axis=1)
    sizes = np.maximum(np.maximum(ends[:-1], ends[1:]), max(1.0, abs(float(clearance))))  # margin(a, b, clearance)
    reach = np.maximum(np.minimum(near0[:-1], near0[1:]), clearance) * (1 + 1e-9) + MARGIN_REL * sizes
    nearest, box_size = np.empty(len(path) - 1), np.empty(len(path) - 1)
    _nearest_in_reach(tree, path, reach, np.empty(max(len(tree.boxes), 1), dtype=np.int64), nearest, box_size)
    size = np.maximum(sizes, box_size)   # margin(a, b, cand, c)
    # far from every box (the clearance inflates a box in each axis: its corners are sqrt(3)
    # c away), by more than the float error of the distance: free, nothing to decide
    far = nearest > clearance * SQRT3 + 4 * MARGIN_REL * size
    for i in range(len(path) - 1):
        if far[i]:
            out.append(SegmentVerdict(i, True, float(nearest[i])))
            continue
        a, b = path[i], path[i + 1]
        lo, hi = np.minimum(a, b) - reach[i], np.maximum(a, b) + reach[i]
        idx = boxes_near(tree, lo, hi)
        cand = blocks[idx]
        hit, entry = hits(a, b, cand, clearance)
        v = SegmentVerdict(i, not hit.any(), float(nearest[i]))
        if hit.any():
            order = np.flatnonzero(hit)
            k = order[np.lexsort((idx[order], entry[order]))[0]]
            t = float(entry[k])
            v.block = int(idx[k])
            v.entry_t = t
            v.entry_point = (a + t * (b - a)).tolist()
            v.depth_m = depth(a, b, cand[k], t, clearance)
            touch, t_box = hits(a, b, cand[k:k + 1])
            v.penetration_m = depth(a, b, cand[k], float(t_box[0]), 0.0) if touch[0] else 0.0
            if touch[0]:
                v.clearance_m = 0.0
        out.append(v)
    return out


def outside_boundary(boundary: np.ndarray, path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(indices of the vertices outside the closed boundary, their distance to it in metres)."""
    path = np.asarray(path, dtype=np.float64).reshape(-1, 3)
    lo, hi = np.asarray(boundary[:3], float), np.asarray(boundary[3:], float)
    gap = np.maximum(np.maximum(lo - path, path - hi), 0.0)
    bad = np.flatnonzero(np.any((path < lo) | (path > hi), axis=1))
    return bad, norms(gap[bad])


GOAL_TOLERANCE_HINT_M = 0.3162   # the course's success rule: within sqrt(0.1) m of the goal


@dataclass
class PathJudgement:
    """The exact verdict on a whole path (metres): ``valid`` and the ``reasons`` it is not."""

    valid: bool
    reasons: list
    length: float
    segments: list                      # SegmentVerdict per segment
    first_collision: int | None
    outside_boundary: list               # vertex indices
    outside_distance_m: list
    start_error_m: float
    goal_error_m: float

    @property
    def colliding(self) -> list:
        return [s for s in self.segments if not s.free]


def judge_path(world_map, path, start, goal, clearance: float = 0.0, goal_tolerance: float = 1e-6) -> PathJudgement:
    """Judge ``path`` (K, 3) exactly: every segment free of the boxes inflated by ``clearance``,
    every vertex inside the closed boundary, the first point at ``start`` (exactly) and the last
    within ``goal_tolerance`` of ``goal``. Reasons name the segment, box, map line and point."""
    path = np.asarray(path, dtype=np.float64).reshape(-1, 3)
    start = np.asarray(start, dtype=np.float64)
    goal = np.asarray(goal, dtype=np.float64)
    verdicts = analyse_path(world_map, path, clearance)
    bad, dist = outside_boundary(world_map.boundary, path)
    length = path_length(path)
    start_err = float(norms(path[0] - start))
    goal_err = float(norms(path[-1] - goal))
    reasons = []
    colliding = [v for v in verdicts if not v.free]
    n = len(verdicts)
    lines = getattr(world_map, "lines", None)
    if colliding:
        v = colliding[0]
        line = int(lines[v.block]) if lines is not None and len(lines) > v.block and lines[v.block] else None
        where = f" (map line {line})" if line else ""
        p = v.entry_point
        zone = "" if v.penetration_m or clearance == 0 else f" (its {clearance:g} m clearance zone only)"
        more = f"; {len(colliding) - 1} more colliding segment{'s' if len(colliding) > 2 else ''}" \
            if len(colliding) > 1 else ""
        reasons.append(f"segment {v.index} of {n} enters block {v.block}{where} at ({p[0]:.4g}, {p[1]:.4g}, "
                       f"{p[2]:.4g}), t = {v.entry_t:.6g}, {v.depth_m:.3g} m deep{zone}{more}")
    if len(bad):
        reasons.append(f"vertex {int(bad[0])} is outside the boundary by {dist[0]:.3g} m"
                       + (f" ({len(bad)} vertices outside)" if len(bad) > 1 else ""))
    if not np.array_equal(path[0], start):
        reasons.append(f"the first point {_fmt(path[0])} is not the start {_fmt(start)} ({start_err:.3g} m away)")
    if not goal_err <= goal_tolerance:
        hint = (f"; the course's rule is --goal-tolerance {GOAL_TOLERANCE_HINT_M:g}"
                if goal_tolerance < GOAL_TOLERANCE_HINT_M and goal_err <= GOAL_TOLERANCE_HINT_M else "")
        reasons.append(f"the last point {_fmt(path[-1])} is {goal_err:.3g} m from the goal {_fmt(goal)} "
                       f"(tolerance {goal_tolerance:g} m{hint})")
    return PathJudgement(not reasons, reasons, length, verdicts, colliding[0].index if colliding else None,
                         bad.tolist(), dist.tolist(), start_err, goal_err)


def _fmt(p) -> str:
    return "(" + ", ".join(f"{v:.6g}" for v in p) + ")"
