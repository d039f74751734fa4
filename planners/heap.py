"""Binary min-heap with decrease-key over preallocated arrays, for the compiled searches.

``heap_pos[v]`` is 0 when v was never pushed, i + 1 when v is at heap index i, and ``CLOSED``
once it has been popped (a closed node must not be pushed again).
"""
from __future__ import annotations

import numba

# The position array doubles as the node state, so no array needs an O(nodes) initial fill:
# large arrays from np.zeros/np.empty are mapped lazily, and only nodes a search touches ever
# cost memory or time (A* relies on this for its grids).
CLOSED = -1


@numba.njit(cache=True, nogil=True)
def heap_push(heap_node, heap_key, heap_pos, size, node, key):
    """Insert ``node`` or decrease its key; returns the new heap size."""
    i = heap_pos[node] - 1
    if i < 0:
        i = size
        size += 1
    while i > 0:
        parent = (i - 1) >> 1
        if heap_key[parent] <= key:
            break
        heap_node[i] = heap_node[parent]
        heap_key[i] = heap_key[parent]
        heap_pos[heap_node[i]] = i + 1
        i = parent
    heap_node[i] = node
    heap_key[i] = key
    heap_pos[node] = i + 1
    return size


@numba.njit(cache=True, nogil=True)
def heap_pop(heap_node, heap_key, heap_pos, size):
    """Remove the minimum and mark it CLOSED; returns (node, new size)."""
    top = heap_node[0]
    heap_pos[top] = CLOSED
    size -= 1
    if size > 0:
        node = heap_node[size]
        key = heap_key[size]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and heap_key[c + 1] < heap_key[c]:
                c += 1
            if heap_key[c] >= key:
                break
            heap_node[i] = heap_node[c]
            heap_key[i] = heap_key[c]
            heap_pos[heap_node[i]] = i + 1
            i = c
        heap_node[i] = node
        heap_key[i] = key
        heap_pos[node] = i + 1
    return top, size
