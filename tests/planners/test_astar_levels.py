"""Coarse-to-fine A* is complete at its resolution: it solves whatever the single-resolution
search at 0.1 m solves, and reports no_path only where that search does too."""
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import maps
from maps.generate import walled_world
from planners import collision
from planners.astar import AStar, AStarParams
from planners.problem import InvalidProblem, Problem, Status

R = 0.1
CLEARANCE = 0.01
BOUND = [0, 0, 0, 6, 4, 2]
START, GOAL = [0.5, 0.5, 1.0], [5.5, 0.5, 1.0]


def _pair(m, start, goal, **kw):
    """(default A*, single-resolution A*) results on one problem at 0.1 m."""
    problem = Problem(m, start, goal, clearance=CLEARANCE, time_limit_s=30)
    multi = AStar(AStarParams(resolution_m=R, **kw)).solve(problem)
    uniform = AStar(AStarParams(resolution_m=R, coarse_factor=1)).solve(problem)
    for res in (multi, uniform):
        assert res.status in (Status.SOLVED, Status.NO_PATH), res.status
        if res.ok:
            assert np.all(collision.segments_free(m, res.path[:-1], res.path[1:]))
            assert np.all(problem.checker().segments_free(res.path[:-1], res.path[1:]))
    return multi, uniform


def slit(w):
    """A 0.2 m wall across x = 3 with a full-height slit w wide in y."""
    return [[2.9, 0, 0, 3.1, 2.0, 2], [2.9, 2.0 + w, 0, 3.1, 4, 2]]


def box_gap(w):
    """Two boxes side by side across the room, a gap w between them, walls above and below."""
    return [[2.5, 0, 0, 3.5, 1.7, 2], [2.5, 1.7 + w, 0, 3.5, 4, 2]]


def window(w):
    """A 1 m thick wall with a square window w x w through it."""
    y0, z0 = 1.83, 0.91
    return [[2.5, 0, 0, 3.5, y0, 2], [2.5, y0 + w, 0, 3.5, 4, 2],
            [2.5, y0, 0, 3.5, y0 + w, z0], [2.5, y0, z0 + w, 3.5, y0 + w, 2]]


def boundary_gap(w):
    """A wall that stops w short of the boundary at y = 4."""
    return [[2.9, 0, 0, 3.1, 4 - w, 2]]


def corner_gap(w):
    """Two walls offset along x whose corners leave a diagonal passage w wide (no faces facing
    each other across it: the gap planes cannot see it)."""
    a = w / np.sqrt(2)
    return [[2.0, 0, 0, 3.0, 2.0, 2], [3.0 + a, 2.0 + a, 0, 4.0, 4, 2]]


KINDS = {"slit": slit, "box_gap": box_gap, "window": window, "boundary_gap": boundary_gap, "corner_gap": corner_gap}


@pytest.mark.parametrize("kind", sorted(KINDS))
@pytest.mark.parametrize("w", [0.11, 0.15, 0.2, 0.25, 0.35])
def test_narrow_openings_solved_whenever_the_fine_lattice_solves(kind, w):
    m = maps.Map(boundary=BOUND, blocks=KINDS[kind](w))
    multi, uniform = _pair(m, START, GOAL)
    if uniform.ok:
        assert multi.ok, f"{kind} {w}: the single-resolution search solves, the default says {multi.status.value}"
    if not multi.ok:
        assert multi.stats.extra["level_spacings_m"] == pytest.approx([0.4, 0.2, 0.1])
        assert uniform.status is Status.NO_PATH


def test_the_openings_are_narrow_enough_to_matter():
    """The worlds above test something: at 0.35 m every kind is passable at 0.1 m, and the
    even 0.4 m lattice alone (no gap planes) misses the slits."""
    for kind, make in KINDS.items():
        m = maps.Map(boundary=BOUND, blocks=make(0.35))
        problem = Problem(m, START, GOAL, clearance=CLEARANCE)
        assert AStar(AStarParams(resolution_m=R, coarse_factor=1)).solve(problem).ok, kind
    m = maps.Map(boundary=BOUND, blocks=slit(0.15))
    problem = Problem(m, START, GOAL, clearance=CLEARANCE)
    assert AStar(AStarParams(resolution_m=0.4, coarse_factor=1)).solve(problem).status is Status.NO_PATH


def test_a_passage_the_coarse_lattices_miss_is_found_on_the_fine_one():
    m = maps.Map(boundary=BOUND, blocks=corner_gap(0.15))
    multi, uniform = _pair(m, START, GOAL)
    assert uniform.ok and multi.ok
    extra = multi.stats.extra
    assert extra["level_spacings_m"] == pytest.approx([0.4, 0.2, 0.1]) and extra["lattice_spacing_m"] == R
    assert all(n >= 0 for n in extra["level_expansions"]) and extra["level_expansions"][-1] > 0


def test_sealed_walls_are_no_path_on_every_level():
    """An opening narrower than the clearance: nothing passes, and the default says so only
    after the fine lattice has."""
    for kind, make in KINDS.items():
        m = maps.Map(boundary=BOUND, blocks=make(0.005))
        multi, uniform = _pair(m, START, GOAL)
        assert uniform.status is Status.NO_PATH and multi.status is Status.NO_PATH, kind
        assert multi.stats.extra["level_spacings_m"] == pytest.approx([0.4, 0.2, 0.1]), kind


def test_the_coarse_lattice_does_the_work_on_open_maps():
    """Where the world is open, the default expands a small fraction of what the
    single-resolution search expands, for a path as short after smoothing."""
    m = maps.load_map("maze")
    s, g = maps.scenario("maze")
    problem = Problem(m, s, g)
    multi = AStar(AStarParams()).solve(problem)
    uniform = AStar(AStarParams(coarse_factor=1)).solve(problem)
    assert multi.ok and uniform.ok
    assert multi.stats.extra["level_spacings_m"] == pytest.approx([0.4])
    assert multi.stats.expansions * 20 < uniform.stats.expansions
    assert multi.length <= uniform.length * 1.001


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1), st.floats(0.11, 0.35), st.floats(0.11, 0.35))
def test_random_walled_worlds_same_verdict_as_the_fine_lattice(seed, door_a, door_b):
    rng = np.random.default_rng(seed)
    m = walled_world(rng, side_m=8.0, height_m=1.5, walls=4, door_min_m=min(door_a, door_b),
                     door_max_m=max(door_a, door_b), boxes=3)
    start, goal = rng.uniform([0.2, 0.2, 0.2], [7.8, 7.8, 1.3], (2, 3))
    try:
        multi, uniform = _pair(m, start, goal)
    except InvalidProblem:
        return   # start or goal in a box: refused, as it should be
    # complete at the resolution: never no_path where the even lattice has a route; and where it
    # finds one the even lattice has not, it went through an opening narrower than the spacing
    # (a wall's end crossing another's door), through a gap plane: an uneven lattice
    assert multi.ok or not uniform.ok, (multi.status, uniform.status)
    if multi.ok and not uniform.ok:
        assert multi.stats.extra["lattice_planes"] > 0, multi.stats.extra
