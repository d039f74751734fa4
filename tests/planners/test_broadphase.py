"""The box tree gives exactly the brute-force answers (the brute force is the oracle)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import maps
from maps.generate import random_forest, split_map
from planners import collision
from planners.collision import segments_free_arrays, segments_free_tree
from planners.geometry.boxtree import BoxTree, build_tree, distance_to_boxes, nearest_boxes
from segments import adversarial_segments


def _agree(m: maps.Map, n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    p0, p1 = adversarial_segments(m, n, rng)
    tree = build_tree(m.blocks)
    fast = segments_free_tree(m.boundary, tree, p0, p1)
    brute = segments_free_arrays(m.boundary, m.blocks, p0, p1)
    bad = np.flatnonzero(fast != brute)
    assert not len(bad), f"{len(bad)} disagreements, e.g. {p0[bad[:2]]} -> {p1[bad[:2]]}"
    assert 0.02 < fast.mean() < 0.98  # both answers are well represented


@pytest.mark.parametrize("name", maps.names())
@pytest.mark.parametrize("k", [1, 2, 4])
def test_tree_matches_brute_force_on_split_maps(name, k):
    """Every block split k x k x k: faces shared by neighbours, segments along them."""
    _agree(split_map(maps.load_map(name), k), 4000, seed=k)


@pytest.mark.parametrize("count", [10, 100, 3000])
def test_tree_matches_brute_force_on_random_forests(count):
    _agree(random_forest(count, np.random.default_rng(count)), 4000, seed=count)


def _mixed_world(rng, n):
    """Boxes from 1 cm to 100 m, some touching, some nested, in a 200 m world."""
    size = 10.0 ** rng.uniform(-2, 2, (n, 3))
    lo = rng.uniform(-100, 100, (n, 3))
    blocks = np.hstack([lo, lo + size])
    touching = blocks[: n // 4].copy()            # neighbours sharing a face with a box
    axis = rng.integers(3, size=len(touching))
    width = touching[np.arange(len(touching)), axis + 3] - touching[np.arange(len(touching)), axis]
    touching[np.arange(len(touching)), axis] += width
    touching[np.arange(len(touching)), axis + 3] += width
    return maps.Map(boundary=[-120, -120, -120, 220, 220, 220], blocks=np.vstack([blocks, touching]))


@pytest.mark.parametrize("seed", range(4))
def test_tree_matches_brute_force_with_mixed_box_sizes(seed):
    rng = np.random.default_rng(seed)
    _agree(_mixed_world(rng, 400), 4000, seed)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 300))
def test_tree_matches_brute_force_hypothesis(seed, n):
    rng = np.random.default_rng(seed)
    lo = np.round(rng.uniform(0, 10, (n, 3)) * 4) / 4   # a coarse lattice: many shared faces and corners
    hi = lo + np.round(rng.uniform(0, 2, (n, 3)) * 4) / 4
    m = maps.Map(boundary=[0, 0, 0, 12, 12, 12], blocks=np.hstack([lo, hi]))
    p0 = np.round(rng.uniform(0, 12, (500, 3)) * 4) / 4
    p1 = np.where(rng.random((500, 1)) < 0.5, np.round(rng.uniform(0, 12, (500, 3)) * 4) / 4,
                  p0 + rng.normal(0, 1, (500, 3)))
    assert np.array_equal(segments_free_tree(m.boundary, build_tree(m.blocks), p0, p1),
                          segments_free_arrays(m.boundary, m.blocks, p0, p1))


def test_tree_layout():
    rng = np.random.default_rng(0)
    boxes = np.hstack([rng.uniform(0, 10, (1000, 3)), rng.uniform(10, 11, (1000, 3))])
    tree = build_tree(boxes)
    assert isinstance(tree, BoxTree)
    real = tree.index >= 0
    assert sorted(tree.index[real]) == list(range(1000))       # every box exactly once
    assert np.array_equal(tree.boxes[real], boxes[tree.index[real]])
    first_leaf = len(tree.nodes) // 2
    per_leaf = len(tree.boxes) // (first_leaf + 1)
    for i in range(len(tree.nodes)):                           # each node contains its subtree
        lo_leaf, hi_leaf = i, i
        while lo_leaf < first_leaf:
            lo_leaf, hi_leaf = 2 * lo_leaf + 1, 2 * hi_leaf + 2
        rows = tree.boxes[(lo_leaf - first_leaf) * per_leaf:(hi_leaf - first_leaf + 1) * per_leaf]
        rows = rows[np.isfinite(rows[:, 0])]
        if len(rows):
            assert np.all(tree.nodes[i, :3] <= rows[:, :3].min(axis=0))
            assert np.all(tree.nodes[i, 3:] >= rows[:, 3:].max(axis=0))
    empty = build_tree(np.zeros((0, 6)))
    assert segments_free_tree(np.array([0, 0, 0, 1, 1, 1.0]), empty, [[0, 0, 0]], [[1, 1, 1]]).all()


def test_nearest_boxes_and_distances_match_brute_force():
    rng = np.random.default_rng(3)
    m = _mixed_world(rng, 300)
    tree = build_tree(m.blocks)
    pts = rng.uniform(-120, 220, (2000, 3))
    gap = np.maximum(np.maximum(m.blocks[None, :, :3] - pts[:, None], pts[:, None] - m.blocks[None, :, 3:]), 0)
    d2 = (gap ** 2).sum(axis=2)
    assert np.allclose(distance_to_boxes(pts, tree), np.sqrt(d2.min(axis=1)))
    rows, dist = np.empty(3, dtype=np.int64), np.empty(3)
    for p, row in zip(pts[:200], d2[:200]):
        assert nearest_boxes(tree, p, 3, rows, dist) == 3
        want = np.lexsort((np.arange(len(row)), row))[:3]  # ties to the lower index
        assert tree.index[rows].tolist() == want.tolist()


def test_public_segments_free_uses_the_same_answers_with_and_without_a_tree():
    m = split_map(maps.load_map("maze"), 2)
    p0, p1 = adversarial_segments(m, 2000, np.random.default_rng(9))
    few = collision.segments_free(m, p0[:3], p1[:3])          # box by box (no tree yet)
    many = collision.segments_free(m, p0, p1)                 # builds and caches the tree
    assert np.array_equal(few, many[:3])
    assert np.array_equal(many, segments_free_arrays(m.boundary, m.blocks, p0, p1))
