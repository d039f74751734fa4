"""The taut stage: the swept-triangle test against an exact reference, lengths against a
reference shortest path on generated worlds of each held-out kind, and the shortening of
anyone's path in its own corridor."""
import functools

import numpy as np
import pytest

from maps.format import Map
from maps.generate import HELD_OUT, walled_world
from planners.collision import BoxChecker
from planners.geometry.triangle import triangle_hits_box
from planners.problem import Problem
from planners.registry import make_planner
from planners.taut import shorten_path, tighten
from reference import reference_free, reference_triangle_hits
from sim.bench.reference import reference_shortest

KINDS = sorted(HELD_OUT)
QUALITY = 1.005   # the bound: default A* and Bi-RRT's median within this of the reference


@functools.lru_cache(maxsize=None)
def world(kind: str, seed: int):
    m, a, b = HELD_OUT[kind](np.random.default_rng(seed))
    ref, path = reference_shortest(m, a, b, clearance=0.01, spacing=0.15)
    return m, a, b, ref, path


def _free_exactly(m, path, clearance=0.01):
    return bool(np.all(reference_free(np.asarray(m.boundary, float), m.blocks, path[:-1], path[1:], grow=clearance)))


def test_triangle_test_agrees_with_exact_clipping():
    rng = np.random.default_rng(3)
    hits = misses = 0
    for _ in range(3000):
        lo = rng.uniform(0, 1, 3)
        box = np.concatenate([lo, lo + rng.uniform(0.05, 0.6, 3)])
        centre = rng.uniform(-0.2, 1.4, 3)
        tri = centre + rng.normal(0, 0.3, (3, 3))
        if rng.random() < 0.2:   # degenerate: a segment, or a point
            tri[2] = tri[1] if rng.random() < 0.5 else (tri[0] + tri[1]) / 2
        ours = bool(triangle_hits_box(tri[0], tri[1], tri[2], box))
        if reference_triangle_hits(*tri, box):
            assert ours, (tri, box)   # a touching or crossing triangle is never called free
            hits += 1
        else:
            # only round-off's guard may call a triangle that misses blocked
            assert not ours or reference_triangle_hits(*tri, box, grow=2e-9), (tri, box)
            misses += 1
    assert hits > 100 and misses > 300


def test_a_triangle_touching_a_box_at_one_corner_is_blocked():
    box = np.array([0.0, 0, 0, 1, 1, 1])
    assert triangle_hits_box(np.array([1.0, 1, 1]), np.array([2.0, 1, 1]), np.array([1.0, 2, 3]), box)
    assert not triangle_hits_box(np.array([1.0 + 1e-6, 1, 1]), np.array([2.0, 1, 1]), np.array([1.5, 2, 3]), box)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("seed", [0, 1])
def test_default_astar_is_as_short_as_the_reference(kind, seed):
    m, a, b, ref, _ = world(kind, seed)
    res = make_planner("astar").solve(Problem(m, a, b))
    assert res.ok and _free_exactly(m, res.path)
    assert res.length <= QUALITY * ref, (res.length, ref)
    st = res.stats
    assert st.taut_residual < 1e-6
    assert st.bends_on_edges == len(res.path) - 2   # every bend rests on an edge
    assert st.final_length <= st.taut_length_before + 1e-12


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("seed", [0, 1])
def test_birrt_median_is_as_short_as_the_reference(kind, seed):
    m, a, b, ref, _ = world(kind, seed)
    lengths = []
    for s in range(5):
        res = make_planner("birrt").solve(Problem(m, a, b), rng=np.random.default_rng(s))
        assert res.ok and _free_exactly(m, res.path)
        lengths.append(res.length)
    assert np.median(lengths) <= QUALITY * ref, (lengths, ref)


# worlds where the coarse lattice searches ranked the ways round wrongly (1.007-1.023 x the
# reference): found in the held-out tables, kept here so that the any-angle searches and the edge
# lattice's route keep them right
WRONG_WAY_ROUND = [("pillars", 18), ("pillars", 20), ("pillars", 23), ("pillars", 25), ("bug_trap", 24)]


@pytest.mark.parametrize("kind, seed", WRONG_WAY_ROUND)
def test_the_shorter_way_round_is_taken(kind, seed):
    m, a, b, ref, _ = world(kind, seed)
    problem = Problem(m, a, b)
    res = make_planner("astar").solve(problem)
    assert res.ok and _free_exactly(m, res.path) and res.length <= QUALITY * ref, (res.length, ref)
    # the test can tell: by lattice lengths alone A* goes round the other side, longer
    assert make_planner("astar", any_angle=False, edge_points=0).solve(problem).length > QUALITY * ref
    lengths = [make_planner("birrt").solve(problem, rng=np.random.default_rng(s)).length for s in range(5)]
    assert np.median(lengths) <= QUALITY * ref, (lengths, ref)


def _wiggled(m, path, rng, clearance=0.01):
    """The path cut into 12 pieces a segment, each new point pushed up to 5 cm aside where
    that keeps it free: the same corridor, longer and with bends in free space."""
    checker = BoxChecker(m, clearance)
    out = [path[0]]
    for p, q in zip(path[:-1], path[1:]):
        for t in np.linspace(0, 1, 13)[1:-1]:
            c = p + t * (q - p)
            for point in (c + rng.uniform(-0.05, 0.05, 3), c):
                # each point kept sees the next corner, so the path stays free whatever follows
                if checker.segments_free([out[-1], point], [point, q]).all():
                    out.append(point)
                    break
        out.append(q)
    return np.array(out)


@pytest.mark.parametrize("kind", KINDS)
def test_shorten_recovers_the_reference_from_a_wiggled_copy(kind):
    m, a, b, ref, path = world(kind, 0)
    long = _wiggled(m, path, np.random.default_rng(1))
    assert _free_exactly(m, long)
    short, st = shorten_path(m, long, 0.01)
    assert np.array_equal(short[0], long[0]) and np.array_equal(short[-1], long[-1])
    assert _free_exactly(m, short)
    assert st["length_before_m"] > 1.01 * ref
    assert st["length_after_m"] <= QUALITY * ref
    assert st["residual"] < 1e-6


def test_shorten_keeps_to_its_side_of_a_pillar():
    """Floor to ceiling, the pillar makes the two ways round different corridors: a path round
    the far side is shortened round the far side, to that side's taut length."""
    m = Map([0, 0, 0, 10, 10, 3], [[4, 3, 0, 6, 6, 3]])
    a, b = np.array([1.0, 5, 1.5]), np.array([9.0, 5, 1.5])
    far = np.array([a, [3, 8, 1.5], [7, 8, 1.5], b])   # round y = 6 (the long way), not y = 3
    short, st = shorten_path(m, far, 0.0)
    assert np.all(short[1:-1, 1] > 6)
    taut = np.hypot(3, 1) * 2 + 2   # a -> (4, 6) -> (6, 6) -> b
    assert st["length_after_m"] == pytest.approx(taut, abs=1e-6)
    near = np.array([a, [3, 1, 1.5], [7, 1, 1.5], b])
    assert shorten_path(m, near, 0.0)[1]["length_after_m"] == pytest.approx(np.hypot(3, 2) * 2 + 2, abs=1e-6)


def test_without_homotopy_the_other_side_is_taken_when_shorter():
    m = Map([0, 0, 0, 10, 10, 3], [[4, 3, 0, 6, 6, 3]])
    a, b = np.array([1.0, 5, 1.5]), np.array([9.0, 5, 1.5])
    far = np.array([a, [3, 8, 1.5], [7, 8, 1.5], b])
    # tighten alone may switch sides (a shortcut across is allowed): still never longer
    short, st = tighten(far, BoxChecker(m, 0.0))
    assert st["length_after_m"] <= st["length_before_m"]


@pytest.mark.parametrize("seed", range(6))
def test_taut_never_lengthens_a_path_or_lets_it_touch(seed):
    rng = np.random.default_rng(seed)
    m = walled_world(rng, walls=5, boxes=10)
    checker = BoxChecker(m, 0.01)
    for _ in range(20):
        a, b = rng.uniform([0.5, 0.5, 0.5], [19.5, 19.5, 3.5], (2, 3))
        if checker.point_free(a) and checker.point_free(b):
            break
    res = make_planner("astar_raw").solve(Problem(m, a, b))
    if not res.ok:
        pytest.skip("no path in this world")
    for homotopy in (False, True):
        short, st = tighten(res.path, checker.copy(), homotopy=homotopy)
        assert np.array_equal(short[0], a) and np.array_equal(short[-1], b)
        assert st["length_after_m"] <= st["length_before_m"] + 1e-12
        assert _free_exactly(m, short)


@pytest.mark.parametrize("kind", KINDS)
def test_held_out_worlds_are_seeded_and_their_ends_are_free(kind):
    for seed in range(30):
        m, a, b = HELD_OUT[kind](np.random.default_rng(seed))
        again = HELD_OUT[kind](np.random.default_rng(seed))
        assert np.array_equal(m.blocks, again[0].blocks) and np.array_equal(a, again[1])
        checker = BoxChecker(m, 0.05)
        assert checker.point_free(a) and checker.point_free(b), (kind, seed)
