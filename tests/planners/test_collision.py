import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import maps
from planners import collision
from planners.geometry.boxtree import distance_to_boxes
from planners.geometry.kernels import ROUNDING_GUARD_M
from reference import reference_free
from segments import adversarial_segments

UNIT = maps.Map(boundary=[-2, -2, -2, 3, 3, 3], blocks=[[0, 0, 0, 1, 1, 1]])


@pytest.mark.slow
@pytest.mark.parametrize("name", maps.names())
def test_exact_checker_matches_exact_reference(name):
    m = maps.load_map(name)
    rng = np.random.default_rng(sum(map(ord, name)))
    p0, p1 = adversarial_segments(m, 10_000, rng)
    ours = collision.segments_free(m, p0, p1)
    ref = reference_free(m.boundary, m.blocks, p0, p1)
    disagree = np.flatnonzero(ours != ref)
    # Colliding segments are never called free.
    assert not np.any(ours & ~ref), f"{len(disagree)} disagreements, e.g. {p0[disagree[:3]]} {p1[disagree[:3]]}"
    # Free segments are called blocked only inside the documented 1e-9 m rounding guard.
    if len(disagree):
        grown = reference_free(m.boundary, m.blocks, p0[disagree], p1[disagree], grow=2 * ROUNDING_GUARD_M)
        assert not np.any(grown), "blocked segments farther than the rounding guard from every box"
    # Both outcomes must be well represented, else the test proves little.
    assert 0.05 < ours.mean() < 0.95


@pytest.mark.parametrize("p0,p1,free", [
    ((0, 0, 0), (0, 0, 0), False),           # zero length, at a corner
    ((0.5, 0.5, 1), (0.5, 0.5, 1), False),   # zero length, on a face
    ((1.5, 0.5, 0.5), (1.5, 0.5, 0.5), True),
    ((2, 0.5, 0.5), (1, 0.5, 0.5), False),   # ends on a face
    ((2, 0.5, 0.5), (1.0001, 0.5, 0.5), True),
    ((-1, 1, 0.5), (2, 1, 0.5), False),      # lies in the face plane y = 1, across the face
    ((-1, 1, 2), (2, 1, 2), True),           # in the plane y = 1 but above the box
    ((-1, -1, 0), (1, 1, 0), False),         # along the bottom face diagonal
    ((-1, 1, 1), (1, -1, 1), False),         # passes exactly through the corner (0, 0, 1)
    ((0.5, -1, 1), (0.5, -1, 2), True),      # parallel to z, outside in y
    ((2, 2, 2), (1, 1, 1), False),           # ends on the corner
    ((-0.5, 0.5, 0), (0.5, -0.5, 0), False),  # grazes the edge x=y=0 at its end z = 0
    ((-0.5, 0.5, -1e-6), (0.5, -0.5, -1e-6), True),
    ((-2, -2, -2), (3, 3, 3), False),
    ((3, 3, 3), (3.0, 3.0, 3.0 + 1e-12), False),  # leaves the boundary
    ((3, 3, 3), (-2, 3, 3), True),           # on the boundary is inside
])
def test_hand_cases(p0, p1, free):
    assert collision.segments_free(UNIT, [p0], [p1])[0] == free
    assert collision.segments_free(UNIT, [p1], [p0])[0] == free
    assert collision.segment_free(UNIT, p0, p1) == free


def test_no_blocks_and_empty_input():
    m = maps.Map(boundary=[0, 0, 0, 1, 1, 1], blocks=np.zeros((0, 6)))
    assert collision.segments_free(m, [[0, 0, 0]], [[1, 1, 1]]).tolist() == [True]
    assert collision.segments_free(m, np.zeros((0, 3)), np.zeros((0, 3))).shape == (0,)
    with pytest.raises(ValueError):
        collision.segments_free(m, np.zeros((2, 3)), np.zeros((3, 3)))


def test_large_batch_is_bounded_and_consistent():
    rng = np.random.default_rng(5)
    lo, hi = np.zeros(3), np.full(3, 10.0)
    corners = rng.uniform(0, 9.5, (600, 3))
    blocks = np.hstack([corners, corners + rng.uniform(0.05, 0.5, (600, 3))])
    m = maps.Map(boundary=np.r_[lo, hi], blocks=blocks)
    p0 = rng.uniform(lo, hi, (100_000, 3))
    p1 = p0 + rng.normal(0, 0.5, p0.shape)
    import tracemalloc
    tracemalloc.start()
    free = collision.segments_free(m, p0, p1)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 200e6
    idx = rng.choice(len(p0), 300, replace=False)
    assert np.array_equal(free[idx], reference_free(m.boundary, m.blocks, p0[idx], p1[idx]))


coord = st.floats(-3, 4, allow_nan=False, width=32)
point = st.tuples(coord, coord, coord)


@settings(max_examples=300, deadline=None)
@given(point, point, st.tuples(st.floats(-2, 2, width=32), st.floats(-2, 2, width=32), st.floats(-2, 2, width=32)))
def test_invariants(a, b, shift):
    a, b, shift = np.array(a), np.array(b), np.array(shift)
    free = collision.segment_free(UNIT, a, b)
    # symmetric in its ends
    assert free == collision.segment_free(UNIT, b, a)
    # free iff both halves are free (the midpoint is exact-ish; allow only the guard band)
    mid = (a + b) / 2
    halves = collision.segment_free(UNIT, a, mid) and collision.segment_free(UNIT, mid, b)
    if free:
        assert halves
    elif halves:
        assert not reference_free(UNIT.boundary, UNIT.blocks, [a], [b], grow=2 * ROUNDING_GUARD_M)[0]
    # translating map and segment together changes nothing (dyadic shift keeps arithmetic exact)
    s = np.round(shift * 8) / 8
    moved = maps.Map(boundary=UNIT.boundary + np.r_[s, s], blocks=UNIT.blocks + np.r_[s, s])
    if reference_free(UNIT.boundary, UNIT.blocks, [a], [b])[0] == free:
        assert collision.segment_free(moved, a + s, b + s) == free


def test_distance_to_boxes():
    d = distance_to_boxes([[0.5, 0.5, 0.5], [2, 0.5, 0.5], [2, 2, 1]], UNIT.blocks)
    assert np.allclose(d, [0, 1, np.sqrt(2)])


def test_checker_inflates_by_clearance():
    checker = collision.BoxChecker(UNIT, clearance=0.1)
    assert checker.segment_free((1.11, 0.5, 0.5), (1.11, 0.5, 0.9))
    assert not checker.segment_free((1.09, 0.5, 0.5), (1.09, 0.5, 0.9))
    assert checker.checks == 2
    with pytest.raises(ValueError):
        collision.BoxChecker(UNIT, clearance=-1)
