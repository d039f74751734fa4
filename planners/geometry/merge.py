"""Merging boxes whose union is a box: the same closed set, from the same numbers, fewer boxes."""
from __future__ import annotations

import numba
import numpy as np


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


def _shared_cross_section(boxes: np.ndarray, a: int) -> np.ndarray:
    """(N,) bool: the boxes whose cross-section across axis ``a`` (the other two axes' bounds)
    may be another box's too: equal hashes of the four bounds' bits (-0.0 taken as 0.0), so
    every box that can merge along ``a`` is in, and a collision only adds one to compare."""
    o1, o2 = (a + 1) % 3, (a + 2) % 3
    bits = np.ascontiguousarray(boxes[:, [o1, o1 + 3, o2, o2 + 3]] + 0.0).view(np.uint64)
    h = bits[:, 0].copy()
    for k in range(1, 4):
        h = (h ^ (h >> np.uint64(29))) * np.uint64(0xBF58476D1CE4E5B9) ^ bits[:, k]   # wraps: a hash
    s = np.sort(h)
    twice = np.unique(s[1:][s[1:] == s[:-1]])
    if not len(twice):
        return np.zeros(len(boxes), dtype=bool)
    return twice[np.minimum(np.searchsorted(twice, h), len(twice) - 1)] == h


def merge_boxes(boxes: np.ndarray) -> np.ndarray:
    """The same closed set with fewer boxes: boxes that share a cross-section and touch or
    overlap along the third axis are merged, along x, y and z in turn until none merges (a map
    whose blocks were cut into pieces gets its blocks back). Exact: only unions that are boxes
    are formed, from the same numbers. When nothing merges, the boxes come back in their order.
    Only boxes whose cross-section another box may share are sorted (a hash finds them), so a
    million boxes of which none can merge cost three hashes and sorts of one number each."""
    b = np.ascontiguousarray(boxes, dtype=np.float64).reshape(-1, 6)
    out = b
    while len(out) > 1:
        n = len(out)
        for a in range(3):
            o1, o2 = (a + 1) % 3, (a + 2) % 3
            cand = _shared_cross_section(out, a)
            if not cand.any():
                continue
            some = out[cand]
            order = np.lexsort((some[:, a], some[:, o2 + 3], some[:, o2], some[:, o1 + 3], some[:, o1]))
            merged = _merge_sorted(np.ascontiguousarray(some[order]), a)
            if len(merged) < len(some):
                out = np.vstack([out[~cand], merged])
        if len(out) == n:
            break
    return b if len(out) == len(b) else out
