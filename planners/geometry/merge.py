"""Merging boxes whose union is a box: the same closed set, from the same numbers, fewer boxes."""
from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _merge_sorted(s: np.ndarray, a: int) -> tuple[np.ndarray, np.ndarray]:
    """Boxes sorted by cross-section (the other two axes' bounds) and then by their low face on
    axis ``a``: each run with one cross-section whose intervals on ``a`` touch or overlap is
    one box (their union is exactly that box). Also returns the row of ``s`` each run starts at."""
    o1, o2 = (a + 1) % 3, (a + 2) % 3
    out = np.empty_like(s)
    first = np.empty(s.shape[0], dtype=np.int64)
    m = 0
    for i in range(s.shape[0]):
        if (m > 0 and out[m - 1, o1] == s[i, o1] and out[m - 1, o1 + 3] == s[i, o1 + 3]
                and out[m - 1, o2] == s[i, o2] and out[m - 1, o2 + 3] == s[i, o2 + 3]
                and s[i, a] <= out[m - 1, a + 3]):
            out[m - 1, a + 3] = max(out[m - 1, a + 3], s[i, a + 3])
        else:
            out[m] = s[i]
            first[m] = i
            m += 1
    return out[:m], first[:m]


@numba.njit(cache=True, nogil=True)
def _shared_kernel(boxes: np.ndarray, a: int, out: np.ndarray) -> None:
    """out[i]: whether box i's hash of its four cross-section bounds' bits (across axis ``a``,
    -0.0 taken as 0.0) is another box's too: an open addressing table of twice the boxes, O(N)."""
    n = boxes.shape[0]
    cols = np.array([(a + 1) % 3, (a + 1) % 3 + 3, (a + 2) % 3, (a + 2) % 3 + 3])
    size = 1
    while size < 2 * n:
        size *= 2
    keys = np.empty(size, dtype=np.uint64)
    counts = np.zeros(size, dtype=np.int32)
    slot = np.empty(n, dtype=np.int64)
    mask = np.uint64(size - 1)
    value = np.empty(4)
    bits = value.view(np.uint64)
    for i in range(n):
        for k in range(4):
            value[k] = boxes[i, cols[k]] + 0.0
        h = bits[0]
        for k in range(1, 4):
            h = (h ^ (h >> np.uint64(29))) * np.uint64(0xBF58476D1CE4E5B9) ^ bits[k]   # wraps: a hash
        j = (h ^ (h >> np.uint64(31))) & mask
        while counts[j] > 0 and keys[j] != h:
            j = (j + np.uint64(1)) & mask
        keys[j] = h
        counts[j] += 1
        slot[i] = j
    for i in range(n):
        out[i] = counts[slot[i]] > 1


def _shared_cross_section(boxes: np.ndarray, a: int) -> np.ndarray:
    """(N,) bool: the boxes whose cross-section across axis ``a`` (the other two axes' bounds)
    may be another box's too (``_shared_kernel``): every box that can merge along ``a`` is in,
    and a hash collision only adds one to compare."""
    out = np.empty(len(boxes), dtype=np.bool_)
    if len(boxes):
        _shared_kernel(np.ascontiguousarray(boxes, dtype=np.float64), a, out)
    return out


def merge_boxes(boxes: np.ndarray, with_source: bool = False):
    """The same closed set with fewer boxes: boxes that share a cross-section and touch or
    overlap along the third axis are merged, along x, y and z in turn until none merges (a map
    whose blocks were cut into pieces gets its blocks back). Exact: only unions that are boxes
    are formed, from the same numbers. When nothing merges, the boxes come back in their order.
    Only boxes whose cross-section another box may share are sorted (a hash table finds them),
    so a million boxes of which none can merge cost three passes over them. ``with_source``:
    also the index (into ``boxes``) of one of each merged box's pieces."""
    b = np.ascontiguousarray(boxes, dtype=np.float64).reshape(-1, 6)
    out, source = b, np.arange(len(b))
    while len(out) > 1:
        n = len(out)
        for a in range(3):
            o1, o2 = (a + 1) % 3, (a + 2) % 3
            cand = _shared_cross_section(out, a)
            if not cand.any():
                continue
            some = out[cand]
            order = np.lexsort((some[:, a], some[:, o2 + 3], some[:, o2], some[:, o1 + 3], some[:, o1]))
            merged, first = _merge_sorted(np.ascontiguousarray(some[order]), a)
            if len(merged) < len(some):
                out = np.vstack([out[~cand], merged])
                source = np.concatenate([source[~cand], source[cand][order][first]])
        if len(out) == n:
            break
    return (out, source) if with_source else out   # nothing merged: ``b`` itself, in its order
