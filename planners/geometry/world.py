"""What a map carries for the checks, computed once per map object and kept while it lives:
its box tree (``world_tree``) and its blocks merged where their union is a box
(``merged_blocks``). A map that cannot be weakly referenced is never cached."""
from __future__ import annotations

import weakref

import numpy as np

from planners.geometry.boxtree import BoxTree, build_tree, tree_rows
from planners.geometry.merge import merge_boxes

_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def map_arrays(world) -> tuple[np.ndarray, np.ndarray]:
    """A map's boundary (6,) and blocks (N, 6), contiguous float64 (anything with ``boundary``
    and ``blocks``)."""
    boundary = np.ascontiguousarray(world.boundary, dtype=np.float64)
    boxes = np.ascontiguousarray(np.asarray(world.blocks, dtype=np.float64).reshape(-1, 6))
    return boundary, boxes


def _cached(world, key: str):
    try:
        return _CACHE.get(world, {}).get(key)
    except TypeError:   # not weak-referenceable
        return None


def _once(world, key: str, make):
    value = _cached(world, key)
    if value is None:
        value = make()
        try:
            _CACHE.setdefault(world, {})[key] = value
        except TypeError:
            pass
    return value


def cached_tree(world) -> BoxTree | None:
    """The map's tree if it has been built, else None (nothing is built)."""
    return _cached(world, "tree")


def world_tree(world) -> BoxTree:
    """The ``BoxTree`` of a map's blocks, built once per map object."""
    return _once(world, "tree", lambda: build_tree(map_arrays(world)[1]))


def merged_blocks(world) -> np.ndarray:
    """``merge_boxes`` of a map's blocks, once per map object."""
    return _merged(world)[0]


def _merged(world) -> tuple[np.ndarray, np.ndarray]:
    return _once(world, "merged", lambda: merge_boxes(map_arrays(world)[1], with_source=True))


def merged_split(world) -> np.ndarray | None:
    """The split of the map's tree (``world_tree``'s ``index``) carried over to its merged
    blocks: each merged box in the row of one of its pieces, the other pieces' rows empty, so
    a tree over the merged blocks costs O(N). None when their trees would have different row
    counts (most pieces merged: the merged blocks need a split of their own)."""
    merged, source = _merged(world)
    blocks = len(map_arrays(world)[1])
    if tree_rows(len(merged)) != tree_rows(blocks):
        return None
    index = world_tree(world).index
    row_of = np.full(blocks + 1, -1, dtype=np.int64)   # the last entry: for the padding rows
    row_of[source] = np.arange(len(merged))
    return row_of[np.where(index >= 0, index, len(row_of) - 1)]


def inflated_tree(world, clearance: float, make) -> BoxTree:
    """The tree of a map's boxes inflated by ``clearance`` (m), built by ``make`` once per map
    object and clearance: the planner's checker and the execution's share it."""
    return _once(world, ("inflated", float(clearance)), make)
