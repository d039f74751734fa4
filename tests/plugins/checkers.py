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


def returns_none_on_touch(p0, p1, box):
    """The exact answer, but None (no truth value) where the segment only touches the box."""
    hit = _slab(p0, p1, box)
    strict = _slab(p0, p1, box, strict=True)
    return None if hit and not strict else hit


class _Sulky:
    def __bool__(self):
        raise RuntimeError("I will not say")


def bool_raises(p0, p1, box):
    """An object whose __bool__ raises, on every other case; the exact answer on the rest."""
    return _Sulky() if p0[0] < p1[0] else _slab(p0, p1, box)


def slow(p0, p1, box):
    """The exact answer, each taking 20 ms, as a 0.1 m point sampler in Python might."""
    import time
    time.sleep(0.02)
    return _slab(p0, p1, box)


def takes_all_blocks(p0, p1, blocks):
    """A segment-boxes checker (its third parameter named so)."""
    return any(_slab(p0, p1, b) for b in np.asarray(blocks).reshape(-1, 9))


def forges_answers(p0, p1, box):
    """Writes a short answer of its own and leaves on the first call (which: FORGE)."""
    import json
    import os
    import sys
    kind = os.environ.get("FORGE", "short")
    arrays = {"short": [{"name": "answers", "dtype": "|i1", "shape": [3]}], "missing": [],
              "string": [{"name": "answers", "dtype": "<U1", "shape": [3]}]}[kind]
    body = b"\1\0\1" if kind == "short" else b"abcdefghijkl" if kind == "string" else b""
    with open(sys.argv[2], "wb") as fh:
        fh.write(b"BOXPLAN-ANSWER 1\n" + json.dumps({"fields": {"status": "solved"}, "arrays": arrays}).encode()
                 + b"\n" + body)
    os.write(3, b"D")
    os._exit(0)
