"""planners.geometry.exact: the validator's verdicts are exact on the doubles (no guard), against the
independent rational references in tests/reference.py."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import maps
from maps.format import parse_map
from planners.geometry.exact import depth, hits, judge_path, segment_box_distance
from reference import _sat_hit, reference_entry
from reference import segment_box_distance as ternary_distance

DYADIC = [-1.0, 0.0, 0.125, 0.5, 1.0, 2.0, 3.0]
DECIMAL = [0.1, 0.3, 3.1, 1e-3, 2.7]
NUDGE = [0.0, 0.0, 0.0, 1e-12, -1e-12, 1e-9, -1e-9, 2.0 ** -40]


def _adversarial_cases(n, seed):
    """Boxes on dyadic and decimal grids; ends on faces, edges, corners or near them."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        lo = rng.choice(DYADIC + DECIMAL, 3)
        hi = lo + rng.choice([1e-3, 0.1, 0.5, 1.0, 2.0], 3)
        box = np.concatenate([lo, hi])

        def point():
            p = np.where(rng.random(3) < 0.6, np.where(rng.random(3) < 0.5, lo, hi), rng.uniform(lo - 1, hi + 1))
            return p + rng.choice(NUDGE, 3)
        a = point()
        b = a.copy() if rng.random() < 0.1 else point()
        if rng.random() < 0.15:  # lying in a plane of the box
            k = rng.integers(3)
            b[k] = a[k]
        yield a, b, box


def test_hits_agree_with_the_rational_reference_on_adversarial_segments():
    wrong = [(a, b, box) for a, b, box in _adversarial_cases(4000, 1) if hits(a, b, box[None])[0][0] != _sat_hit(a, b, box)]
    assert not wrong, wrong[:3]


def test_hits_with_a_clearance_agree_with_the_reference_on_grown_boxes():
    from fractions import Fraction

    for c in (0.01, 0.1, 1e-9):
        wrong = [(a, b) for a, b, box in _adversarial_cases(800, 2)
                 if hits(a, b, box[None], c)[0][0] != _sat_hit(a, b, box, Fraction(c))]
        assert not wrong, (c, wrong[:3])


@settings(max_examples=400, deadline=None)
@given(st.lists(st.sampled_from(DYADIC + DECIMAL), min_size=6, max_size=6),
       st.lists(st.floats(-4, 4, allow_nan=False), min_size=6, max_size=6),
       st.lists(st.sampled_from(NUDGE), min_size=6, max_size=6))
def test_hits_exact_property(box_values, ends, nudges):
    lo = np.minimum(box_values[:3], box_values[3:])
    hi = np.maximum(box_values[:3], box_values[3:])
    box = np.concatenate([lo, hi])
    a = np.array(ends[:3]) + nudges[:3]
    b = np.array(ends[3:]) + nudges[3:]
    assert hits(a, b, box[None])[0][0] == _sat_hit(a, b, box)


def test_no_guard_a_segment_1e_12_from_a_face_is_free_and_one_on_it_is_not():
    box = np.array([[0.0, 0.0, 0.0, 1.0, 1.0, 1.0]])
    above = hits([-1, 0.5, 1 + 1e-12], [2, 0.5, 1 + 1e-12], box)[0][0]
    on = hits([-1, 0.5, 1.0], [2, 0.5, 1.0], box)[0][0]
    assert not above and on


def test_huge_coordinates_and_long_segments_stay_exact():
    box = np.array([1e12, 1e12, 1e12, 1e12 + 1.0, 1e12 + 1.0, 1e12 + 1.0])
    for a, b in [([1e12 - 5e5, 1e12 + 0.5, 1e12 + 0.5], [1e12 + 5e5, 1e12 + 0.5, 1e12 + 0.5]),
                 ([0.0, 1e12 + 1.0, 1e12], [2e12, 1e12 + 1.0 + 2 ** -14, 1e12])]:
        assert hits(np.array(a), np.array(b), box[None])[0][0] == _sat_hit(a, b, box)


def test_entry_parameter_is_the_exact_first_contact():
    n = 0
    for a, b, box in _adversarial_cases(1500, 3):
        hit, t = hits(a, b, box[None])
        ref = reference_entry(a, b, box)
        assert hit[0] == (ref is not None)
        if ref is not None:
            n += 1
            assert abs(t[0] - float(ref)) <= 1e-12, (a, b, box, t[0], float(ref))
    assert n > 300


def test_segment_distance_matches_a_ternary_search():
    rng = np.random.default_rng(4)
    boxes = rng.uniform(0, 4, (40, 3))
    boxes = np.hstack([boxes, boxes + rng.uniform(0.05, 1.0, (40, 3))])
    for _ in range(20):
        a, b = rng.uniform(-1, 5, 3), rng.uniform(-1, 5, 3)
        mine = segment_box_distance(a, b, boxes)
        ref = np.array([ternary_distance(a[None], b[None], bx[None])[0] for bx in boxes])
        np.testing.assert_allclose(mine, ref, atol=1e-9)


def test_depth_is_the_deepest_point_inside():
    box = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
    assert depth([-1, 0.5, 0.5], [2, 0.5, 0.5], box, 1 / 3) == pytest.approx(0.5)
    assert depth([-1, 0.2, 0.5], [2, 0.2, 0.5], box, 1 / 3) == pytest.approx(0.2)
    assert depth([-1, 0.5, 1.0], [2, 0.5, 1.0], box, 1 / 3) == 0.0   # grazing the top face


MAP = """boundary -1 -1 -1 11 11 11
# two walls and a post
block 2 -1 -1 2.5 11 11
block 6 -1 -1 6.5 11 11

block 4 4 4 4.5 4.5 4.5
"""


def test_first_collision_names_the_right_segment_box_line_and_point():
    m = parse_map(MAP, "walls.txt")
    path = np.array([[0, 0, 0], [1, 1, 1], [1.5, 8, 1], [4.25, 4.25, 4.25], [9, 4.25, 4.25]], float)
    j = judge_path(m, path, path[0], path[-1])
    assert not j.valid and j.first_collision == 2
    seg = j.segments[2]
    assert seg.block == 0 and m.lines[0] == 3
    ref = reference_entry(path[2], path[3], m.blocks[0])
    assert seg.entry_t == pytest.approx(float(ref), abs=1e-15)
    np.testing.assert_allclose(seg.entry_point, path[2] + float(ref) * (path[3] - path[2]), atol=1e-15)
    # segment 3 starts inside the post (block 2, line 6) and then meets the second wall: the post first
    assert j.segments[3].block == 2 and j.segments[3].entry_t == 0.0 and m.lines[2] == 6
    assert "segment 2 of 4 enters block 0 (map line 3)" in j.reasons[0]
    assert [s.index for s in j.colliding] == [2, 3]


def test_boundary_start_and_goal_are_judged_exactly():
    m = maps.load_map("single_cube")
    s, g = maps.scenario("single_cube")
    top = m.boundary[5]
    out = np.array([s, [s[0], s[1], top + 1e-9], [g[0], g[1], top], g])
    j = judge_path(m, out, s, g)
    assert j.outside_boundary == [1] and j.outside_distance_m[0] == pytest.approx(1e-9, rel=1e-3)
    assert any("outside the boundary" in r for r in j.reasons)
    on = out.copy()
    on[1, 2] = top      # on the boundary is inside
    assert judge_path(m, on, s, g).valid
    short = on.copy()
    short[-1] = g - [0.2, 0, 0]
    j = judge_path(m, short, s, g)
    assert not j.valid and j.goal_error_m == pytest.approx(0.2) and "--goal-tolerance 0.3162" in j.reasons[0]
    assert judge_path(m, short, s, g, goal_tolerance=0.3162).valid
    j = judge_path(m, on[1:], s, g)
    assert any("is not the start" in r for r in j.reasons)


def test_map_lines_from_both_parsers():
    from maps.format import parse_lines

    m = parse_map(MAP, "walls.txt")
    assert m.lines.tolist() == [3, 4, 6]
    assert parse_lines(MAP, "walls.txt").lines.tolist() == [3, 4, 6]
    assert parse_map(MAP.replace("# two", "boundaryX") if False else MAP + "block 0 0 0 1 1 1 1 2 3 # c\n").lines[-1] == 7
