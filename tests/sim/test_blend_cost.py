"""The blend's cost is bounded by the polyline, not by how it is drawn: a dense polyline is
searched as the corners of its chords (no cap on either), the speed ladder never goes
below its floor (a loop, whose start-goal bound is 0, once asked for a v_max of 1e-6 m/s and
failed), and the ladder's pruning bound holds for every motion it skips."""
import itertools
import math
import time

import numpy as np
import pytest

import maps
from planners import registry
from planners.geometry.boxtree import build_tree
from planners.problem import Problem
from sim.motion.blend import (LADDER_OCTAVES, BlendParams, _reach_speed, _vertex_reach, _visit_length,
                              ladder_floor, speed_ladder, time_blended)
from sim.motion.fillet import MAX_TURN_RAD, Fillet
from sim.motion.trajectory import LIMIT_RANGE, Limits, time_polyline

ROOM = maps.load_map("room")
A, B = np.array([1.0, 5.0, 1.5]), np.array([1.5, 5.5, 1.5])   # a free stretch of the room


def _checker(pts):
    return Problem(ROOM, pts[0], pts[-1], clearance=0.0).checker()


def _zigzag(n: int) -> np.ndarray:
    """n points from A to B, every other one 1 mm up: n - 2 sharp little corners."""
    pts = A + np.linspace(0, 1, n)[:, None] * (B - A)
    pts[1:-1:2, 2] += 1e-3
    return pts


def _loop(n: int) -> np.ndarray:
    """Out from A towards B and back 0.2 m higher, to A itself: start == goal, n corners."""
    half = A + np.linspace(0, 1, n // 2 + 1)[:, None] * (B - A)
    back = half[::-1][1:].copy()
    back[:, 2] += 0.2
    pts = np.vstack([half, back])
    pts[1:-1:2, 0] += 1e-3
    pts[-1] = A
    return pts


def test_a_dense_wiggle_is_passed_as_one_chord_quickly():
    """2,000 points 1 mm off the line (it stopped at each of the 1,998 when a cap held)."""
    pts = _zigzag(2000)
    ch = _checker(pts)
    t0 = time.perf_counter()
    b = time_blended(pts, Limits(), ch.tree, ch.boundary)
    took = time.perf_counter() - t0
    assert b.stopped == [] and len(b.blended) == 1998 and list(b.searched) == [0, 1999]
    straight = time_polyline(pts[[0, -1]], Limits()).duration
    assert b.duration == pytest.approx(straight, rel=1e-9)
    assert took < 60          # guards a hang only; it took 8 minutes when every corner was searched


def test_every_corner_of_a_long_polyline_is_searched():
    """A polyline with more corners than the old cap of 64, each a real bend (the chords cannot
    skip any): all are searched and blended, and the motion beats stopping at each."""
    k = np.arange(72)
    pts = np.c_[1.0 + 0.5 * k, 1.0 + 0.6 * (k % 2), np.full(len(k), 1.5)]     # bends of 100 degrees
    boundary = np.array([0.0, 0, 0, 40, 3, 3])
    b = time_blended(pts, Limits(), build_tree(np.array([[0.0, 2.5, 0, 40, 3, 3]])), boundary)
    assert len(b.searched) == 72 and b.searches >= 1
    assert len(b.blended) == 70 and b.duration < 0.75 * b.rest_to_rest_s      # 0.66 measured


def test_a_loop_blends_within_the_ladders_floor():
    pts = np.array([A, B, [1.0, 5.5, 1.5], A])
    ch = _checker(pts)
    b = time_blended(pts, Limits(), ch.tree, ch.boundary)
    assert b.duration < b.rest_to_rest_s and b.blended
    assert b.searches <= 2 * LADDER_OCTAVES + 1


@pytest.mark.parametrize("v", [0.001, 0.5, 2.0, 1e6])
def test_the_ladder_stays_between_its_floor_and_the_reach(v):
    for reach in (1e-9, 1e-3, 0.7, 15.0):
        ladder = speed_ladder(Limits(v_max=v), reach)
        floor = ladder_floor(reach)
        assert floor >= LIMIT_RANGE[0]
        assert all(floor * (1 - 1e-12) <= s for s in ladder) and ladder[0] <= max(reach, floor) * (1 + 1e-12)
        assert ladder == sorted(ladder, reverse=True) and len(ladder) <= 2 * LADDER_OCTAVES + 2


@pytest.mark.slow
def test_raising_v_max_across_the_floor_never_slows_a_loop():
    pts = _loop(8)
    ch = _checker(pts)
    floor = ladder_floor(_reach_speed(pts, Limits(), BlendParams()))
    durations = [time_blended(pts, Limits(v_max=v), ch.tree, ch.boundary).duration
                 for v in (floor / 2, floor * 0.999, floor, floor * 1.5, 4 * floor, 0.5, 2.0)]
    assert all(b <= a * (1 + 1e-12) for a, b in zip(durations, durations[1:])), durations
    below = time_blended(pts, Limits(v_max=floor / 2), ch.tree, ch.boundary)
    # it stops at every corner of its chords (the 1 mm steps are passed on them)
    chords = time_polyline(below.points[below.searched], Limits(v_max=floor / 2)).duration
    assert below.searches == 0 and below.duration == pytest.approx(chords, rel=1e-12)
    assert below.duration <= below.rest_to_rest_s and len(below.searched) < len(pts)


def test_fillets_grow_with_speed_and_turn_so_the_sharpest_fastest_bounds_them():
    for limits in (Limits(), Limits(v_max=5, a_max=0.5, j_max=100), Limits(v_max=0.05, a_max=20, j_max=1)):
        big = Fillet.make(MAX_TURN_RAD, limits.v_max, limits)
        for turn, frac in itertools.product(np.linspace(0.01, MAX_TURN_RAD * (1 - 1e-9), 25), (0.05, 0.2, 0.5, 0.9, 1.0)):
            f = Fillet.make(float(turn), frac * limits.v_max, limits)
            assert f.tangent_m <= big.tangent_m * (1 + 1e-9) and f.depth_m <= big.depth_m * (1 + 1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["maze", "tower", "room"])
def test_every_blended_motion_passes_within_its_reach_of_each_vertex(name):
    """The pruning bound's premise, on the motions actually made at several speeds of the ladder."""
    m = maps.load_map(name)
    problem = Problem(m, *maps.scenario(name))
    ch = problem.checker()
    pts = registry.make_planner("astar").solve(problem).path
    for v in (2.0, 1.0, 0.5):
        limits = Limits(v_max=v)
        b = time_blended(pts, limits, ch.tree, ch.boundary)
        _, pos = b.sample(0.002)
        corners = b.points[b.searched]
        radii = _vertex_reach(corners, limits, BlendParams(), frozenset())
        where = 0
        for k, (p, r) in enumerate(zip(corners, radii)):   # in order along the motion
            d = np.linalg.norm(pos[where:] - p, axis=1)
            near = np.flatnonzero(d <= r + 1e-9)
            assert len(near), f"{name} at v_max {v}: vertex {k} never within {r:.3f} m"
            where += int(near[0])
        length = float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum())
        assert _visit_length(corners, radii) <= length + 1e-6
        assert _visit_length(corners, radii) >= math.dist(b.points[0], b.points[-1]) - 1e-12
