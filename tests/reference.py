"""Independent exact references for the tests (no code shared with the packages).

Segment/box intersection by the separating-axis theorem in exact rational arithmetic on the
float inputs: a segment (centre c, half-vector h) and a closed box (centre b, half-extents e)
are disjoint iff some axis L among the box normals and h x box normals separates them strictly.
"""
from fractions import Fraction

import numpy as np


def _sat_hit(p0, p1, box, grow=Fraction(0)):
    a = [Fraction(float(v)) for v in p0]
    b = [Fraction(float(v)) for v in p1]
    lo = [Fraction(float(v)) - grow for v in box[:3]]
    hi = [Fraction(float(v)) + grow for v in box[3:]]
    c = [(a[i] + b[i]) / 2 - (lo[i] + hi[i]) / 2 for i in range(3)]
    h = [(b[i] - a[i]) / 2 for i in range(3)]
    e = [(hi[i] - lo[i]) / 2 for i in range(3)]
    axes = [(1, 0, 0), (0, 1, 0), (0, 0, 1)]
    for n in list(axes):
        axes.append((h[1] * n[2] - h[2] * n[1], h[2] * n[0] - h[0] * n[2], h[0] * n[1] - h[1] * n[0]))
    for L in axes:
        dist = abs(sum(c[i] * L[i] for i in range(3)))
        reach = sum(e[i] * abs(L[i]) for i in range(3)) + abs(sum(h[i] * L[i] for i in range(3)))
        if dist > reach:
            return False
    return True


def reference_free(boundary, blocks, p0, p1, grow=0.0):
    """(M,) bool, exact: both ends in the closed boundary, no closed box (grown by ``grow``) touched."""
    p0 = np.asarray(p0, float).reshape(-1, 3)
    p1 = np.asarray(p1, float).reshape(-1, 3)
    blocks = np.asarray(blocks, float).reshape(-1, 6)
    g = Fraction(grow)
    inside = np.all((p0 >= boundary[:3]) & (p0 <= boundary[3:]) & (p1 >= boundary[:3]) & (p1 <= boundary[3:]), axis=1)
    out = inside.copy()
    seg_lo, seg_hi = np.minimum(p0, p1), np.maximum(p0, p1)
    for m in np.flatnonzero(inside):
        # Exact prefilter: a box whose closed extent misses the segment's bounding box cannot touch it.
        near = np.all((blocks[:, :3] - grow <= seg_hi[m]) & (blocks[:, 3:] + grow >= seg_lo[m]), axis=1)
        for k in np.flatnonzero(near):
            if _sat_hit(p0[m], p1[m], blocks[k], g):
                out[m] = False
                break
    return out


def segment_box_distance(p0, p1, boxes, iters=80):
    """Distance (m) of each segment to the nearest box, by ternary search (convex in t)."""
    p0 = np.asarray(p0, float)
    p1 = np.asarray(p1, float)
    boxes = np.asarray(boxes, float).reshape(-1, 6)

    def dist(t):
        p = p0 + t[:, None] * (p1 - p0)
        gap = np.maximum(np.maximum(boxes[None, :, :3] - p[:, None], p[:, None] - boxes[None, :, 3:]), 0)
        return np.sqrt((gap ** 2).sum(axis=2))

    lo = np.zeros((len(p0), len(boxes)))
    hi = np.ones_like(lo)
    best = np.minimum(dist(np.zeros(len(p0))), dist(np.ones(len(p0))))
    for k in range(len(boxes)):
        a, b = lo[:, k], hi[:, k]
        for _ in range(iters):
            m1, m2 = a + (b - a) / 3, b - (b - a) / 3
            left = dist(m1)[:, k] < dist(m2)[:, k]
            b = np.where(left, m2, b)
            a = np.where(left, a, m1)
        best[:, k] = np.minimum(best[:, k], dist(a)[:, k])
    return best.min(axis=1) if len(boxes) else np.full(len(p0), np.inf)


def reference_entry(p0, p1, box, grow=0.0):
    """The exact smallest t in [0, 1] with p0 + t (p1 - p0) in the closed box grown by ``grow``
    (None when there is none): per axis, the exact interval where the coordinate is inside."""
    g = Fraction(grow)
    lo_t, hi_t = Fraction(0), Fraction(1)
    for i in range(3):
        a, b = Fraction(float(p0[i])), Fraction(float(p1[i]))
        lo, hi = Fraction(float(box[i])) - g, Fraction(float(box[i + 3])) + g
        if a == b:
            if not lo <= a <= hi:
                return None
            continue
        ends = sorted([(lo - a) / (b - a), (hi - a) / (b - a)])
        lo_t, hi_t = max(lo_t, ends[0]), min(hi_t, ends[1])
    return lo_t if lo_t <= hi_t else None


def reference_triangle_hits(a, b, c, box, grow=0.0):
    """Triangle a, b, c meets the closed box (grown by ``grow``), exactly: the triangle clipped by
    the box's six closed half-spaces (Sutherland-Hodgman in rational arithmetic) is not empty."""
    poly = [[Fraction(float(v)) for v in p] for p in (a, b, c)]
    g = Fraction(grow)
    for d in range(3):
        for lo_side in (True, False):
            bound = Fraction(float(box[d])) - g if lo_side else Fraction(float(box[d + 3])) + g

            def inside(p):
                return p[d] >= bound if lo_side else p[d] <= bound
            out = []
            for i, p in enumerate(poly):
                q = poly[(i + 1) % len(poly)]
                if inside(p):
                    out.append(p)
                if inside(p) != inside(q):
                    t = (bound - p[d]) / (q[d] - p[d])
                    out.append([p[k] + t * (q[k] - p[k]) for k in range(3)])
            poly = out
            if not poly:
                return False
    return True
