"""Segment-vs-box checkers for the tests: the exact one wrapped as a user would, and defective ones
(the course report's |d| < eps parallel rejection, a strict comparison, an entry-only interval,
float32 boxes). They import only NumPy: a user's file knows nothing of ours."""
import numpy as np


def _slab(p0, p1, box, eps=0.0, strict=False, entry_only=False, dtype=np.float64):
    p0 = np.asarray(p0, dtype=dtype)
    p1 = np.asarray(p1, dtype=dtype)
    lo = np.asarray(box[:3], dtype=dtype)
    hi = np.asarray(box[3:6], dtype=dtype)
    d = p1 - p0
    tmin, tmax = -np.inf, np.inf
    for i in range(3):
        if abs(d[i]) <= eps:
            if p0[i] < lo[i] or p0[i] > hi[i]:
                return False
            continue
        t0, t1 = (lo[i] - p0[i]) / d[i], (hi[i] - p0[i]) / d[i]
        tmin, tmax = max(tmin, min(t0, t1)), min(tmax, max(t0, t1))
    if entry_only:
        return bool(tmin <= tmax and 0 <= tmin <= 1)
    if strict:
        return bool(tmin < tmax and tmin < 1 and tmax > 0)
    return bool(tmin <= tmax and tmin <= 1 and tmax >= 0)


def correct(p0, p1, box):
    """True when the segment touches the closed box (exact slab with d == 0 handled exactly)."""
    return _slab(p0, p1, box)


def correct_free(p0, p1, box):
    return not _slab(p0, p1, box)


def correct_many(p0, p1, boxes):
    return any(_slab(p0, p1, b) for b in boxes)


def eps_parallel(p0, p1, box):
    """The course report's rule: |d_i| < 1e-6 means parallel, rejected when p0 is outside the slab."""
    return _slab(p0, p1, box, eps=1e-6)


def strict_compare(p0, p1, box):
    """tmin < tmax: open boxes, so touching is free."""
    return _slab(p0, p1, box, strict=True)


def entry_only(p0, p1, box):
    """A hit only when the entry parameter lies in [0, 1]: a segment starting inside is free."""
    return _slab(p0, p1, box, entry_only=True)


def float32_boxes(p0, p1, box):
    """The exact slab, on the box's coordinates rounded to float32 (as numpy.loadtxt(..., dtype='f')
    gives them), the segment's kept in float64."""
    return _slab(p0, p1, np.asarray(box, dtype=np.float32).astype(np.float64))


def always_raises(p0, p1, box):
    raise RuntimeError("not implemented yet")
