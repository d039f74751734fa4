"""Pieces of one box are one box to the planners: the free space decides what they do, not the
way it is cut into boxes."""
import numpy as np
import pytest

import maps
from maps.generate import split_map
from planners.birrt import BiRRT
from planners.collision import BoxChecker, segments_free_arrays
from planners.geometry.lattice import narrow_gaps
from planners.geometry.merge import merge_boxes
from planners.problem import Problem


def _rows(boxes) -> list:
    return sorted(map(tuple, np.asarray(boxes, float).tolist()))


def test_a_split_map_merges_back_into_its_blocks():
    m = maps.load_map("maze")
    for k in (2, 4):
        assert _rows(merge_boxes(split_map(m, k).blocks)) == _rows(m.blocks)


def test_nothing_merges_on_the_bundled_maps_and_their_order_is_kept():
    for name in maps.names():
        blocks = np.asarray(maps.load_map(name).blocks, dtype=np.float64)
        assert np.array_equal(merge_boxes(blocks), blocks)


def test_merging_keeps_the_closed_set_exactly():
    """Random boxes cut into random pieces (touching and overlapping along an axis): every
    segment meets the merged boxes exactly when it meets the pieces."""
    rng = np.random.default_rng(7)
    bound = np.array([0, 0, 0, 10, 10, 10.0])
    for _ in range(20):
        base = []
        for _ in range(int(rng.integers(1, 6))):
            lo = rng.uniform(0, 8, 3)
            base.append(np.concatenate([lo, lo + rng.uniform(0.2, 2, 3)]))
        pieces = []
        for box in base:
            a = int(rng.integers(3))
            cuts = np.sort(rng.uniform(box[a], box[a + 3], int(rng.integers(1, 4))))
            edges = np.concatenate([[box[a]], cuts, [box[a + 3]]])
            for lo, hi in zip(edges[:-1], edges[1:]):
                piece = box.copy()
                piece[a], piece[a + 3] = lo, min(hi + (0.1 if rng.random() < 0.3 else 0.0), box[a + 3])
                pieces.append(piece)
        pieces = np.array(pieces)
        merged = merge_boxes(pieces)
        assert len(merged) <= len(base)
        p0, p1 = rng.uniform(0, 10, (3000, 3)), rng.uniform(0, 10, (3000, 3))
        # segments that end on faces and corners of the pieces too
        corners = pieces[rng.integers(len(pieces), size=500)][:, [0, 1, 2]]
        p0 = np.vstack([p0, corners])
        p1 = np.vstack([p1, rng.uniform(0, 10, (500, 3))])
        assert np.array_equal(segments_free_arrays(bound, merged, p0, p1), segments_free_arrays(bound, pieces, p0, p1))


def test_the_checker_of_a_split_map_is_the_checker_of_the_map():
    m = maps.load_map("maze")
    split = split_map(m, 4)
    a, b = BoxChecker(m, 0.01), BoxChecker(split, 0.01)
    assert len(split.blocks) == 1280 and _rows(a.boxes) == _rows(b.boxes)


def test_bi_rrt_sees_the_same_lattice_planes_and_finds_the_same_path_on_a_split_map():
    """The lead lattice's gap planes come from the checker's boxes; on the maze split 4x4x4 they
    are the maze's, and so is every step of the search."""
    m = maps.load_map("maze")
    split = split_map(m, 4)
    start, goal = maps.scenario("maze")
    plain, cut = Problem(m, start, goal), Problem(split, start, goal)
    bound = np.asarray(m.boundary, float)
    for r in (0.3, 0.6, 1.2):
        for g, h in zip(narrow_gaps(bound, plain.checker().boxes, r), narrow_gaps(bound, cut.checker().boxes, r)):
            assert np.array_equal(g, h)
    for seed in (0, 1):
        x = BiRRT().solve(plain, rng=np.random.default_rng(seed))
        y = BiRRT().solve(cut, rng=np.random.default_rng(seed))
        assert x.ok and y.ok and np.array_equal(x.path, y.path)
        assert x.stats.extra["lead_resolution_m"] == y.stats.extra["lead_resolution_m"]


def test_a_cluttered_axis_gets_no_gap_planes_at_any_box_count():
    """Many boxes close together along x but side by side in y (no two face each other) beside
    one real opening: the sweep would examine every pair; it stops at its pair budget and calls
    the axis cluttered (no planes on it), where a switch on the box count used to turn the
    planes off on every axis of every large map."""
    n = 20_000    # 2e8 pairs within 2 m along x, against a budget of 160,000
    x = np.arange(n) * 1e-4
    y = np.arange(n) * 2.0 / n
    clutter = np.column_stack([x, y, np.zeros(n), x + 5e-5, y + 1e-4, np.ones(n)])
    opening = np.array([[5, 5, 5, 6, 9, 9], [6.5, 5, 5, 7, 9, 9.0]])   # 0.5 m apart along x
    bound = np.array([0, 0, 0, 10, 10, 10.0])
    assert narrow_gaps(bound, opening, 2.0)[0] == pytest.approx([6.25])
    gaps = narrow_gaps(bound, np.vstack([clutter, opening]), 2.0)
    assert len(gaps[0]) == 0
    assert gaps[2] == pytest.approx([9.5])   # z is not cluttered: it keeps its opening (under the roof)


def test_pieces_among_a_dust_of_unmergeable_boxes_still_merge():
    """Only boxes whose cross-section another may share are sorted and merged (a hash picks
    them): a split maze hidden in 20,000 random boxes merges back into its 20 blocks, the dust
    stays as it is, and -0.0 and 0.0 are the same bound."""
    rng = np.random.default_rng(3)
    lo = rng.uniform(0, 30, (20_000, 3))
    dust = np.hstack([lo, lo + rng.uniform(1e-3, 1e-2, lo.shape)])
    m = maps.load_map("maze")
    mixed = np.vstack([dust[:10_000], split_map(m, 2).blocks, dust[10_000:]])
    assert _rows(merge_boxes(mixed)) == _rows(np.vstack([dust, m.blocks]))
    signed = np.array([[-0.0, 0, 0, 1, 1, 1], [0.0, 0, 1, 1, 1, 2]])
    assert _rows(merge_boxes(signed)) == [(0.0, 0.0, 0.0, 1.0, 1.0, 2.0)]


def test_a_few_merges_in_a_large_map_keep_the_maps_split():
    """A large map of which a few pieces merge: each merged box contains the piece named as its
    source, and the checker's tree, built on the map's own split carried over to the merged
    boxes, answers as a tree with a split of its own does."""
    from planners.collision import segments_free_tree
    from planners.geometry.boxtree import build_tree
    from planners.geometry.world import merged_split

    rng = np.random.default_rng(5)
    lo = np.round(rng.uniform(0, 9, (30_000, 3)), 3)
    dust = np.hstack([lo, lo + 0.002])
    pieces = np.array([[1, 1, 1, 2, 2, 2], [2, 1, 1, 3, 2, 2], [5, 5, 5, 6, 6, 6], [5, 5, 6, 6, 6, 7.0]])
    blocks = np.vstack([dust[:100], pieces, dust[100:]])
    merged, source = merge_boxes(blocks, with_source=True)
    assert len(merged) == len(blocks) - 2
    assert np.all(merged[:, :3] <= blocks[source, :3]) and np.all(merged[:, 3:] >= blocks[source, 3:])
    m = maps.Map(boundary=[0, 0, 0, 10, 10, 10], blocks=blocks)
    assert merged_split(m) is not None
    checker = BoxChecker(m, 0.01)
    own = build_tree(checker.boxes)
    a = rng.uniform(0, 10, (3000, 3))
    b = a + rng.normal(0, 1.0, a.shape)
    assert np.array_equal(checker.segments_free(a, b), segments_free_tree(checker.boundary, own, a, b))
    assert not checker.segments_free([[1.5, 1.5, 1.5]], [[2.5, 1.5, 1.5]])[0]
