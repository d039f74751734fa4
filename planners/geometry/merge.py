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
