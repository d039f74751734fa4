"""Blended execution: certified corner moves, never slower than stopping, limits as norms."""
import numpy as np
import pytest

import maps
from planners import registry
from planners.collision import build_tree, distance_to_boxes, segments_free
from planners.corridor import box_free, grow_box
from planners.problem import Problem
from sim.blend import _frame_move, enclosure, time_blended
from sim.trajectory import Limits, time_polyline

LIMITS = Limits()
BOUNDARY = np.array([-20, -20, -20, 20, 20, 20.0])


def _bend(angle_deg: float, inner: bool):
    a = np.radians(angle_deg)
    pts = np.array([[-10, 0, 0], [0, 0, 0], [10 * np.cos(a), 10 * np.sin(a), 0]])
    # a box hugging the inside of the turn at the vertex, as on a shortest path
    boxes = np.array([[-5, 1e-7, -1, -1e-7, 5, 1.0]]) if inner else np.zeros((0, 6))
    return pts, boxes


def _dense(traj, n=4000):
    t = np.linspace(0, traj.duration, n)
    return t, *traj.states(t)


@pytest.mark.parametrize("angle", [30, 45])
def test_a_bend_is_passed_faster_than_stopping_and_never_cuts_inside(angle):
    pts, boxes = _bend(angle, inner=True)
    traj = time_blended(pts, LIMITS, build_tree(boxes), BOUNDARY)
    assert traj.duration < traj.rest_to_rest_s - 0.05 and traj.blended == [1]
    t, pos, vel, acc = _dense(traj)
    assert distance_to_boxes(pos, boxes).min() > 0          # never enters the box on the inside
    assert np.all(traj.corridor_violation(t, pos) == 0)
    for piece in traj.pieces:                               # every corner move inside its own box
        if piece.kind == "loop":
            sel = (t >= piece.t0) & (t <= piece.t0 + piece.duration)
            assert box_free(boxes, piece.box[:3], piece.box[3:])
            assert np.all(pos[sel] >= piece.box[:3]) and np.all(pos[sel] <= piece.box[3:])
    assert np.linalg.norm(vel, axis=1).max() <= LIMITS.v_max * (1 + 1e-9)
    assert np.linalg.norm(acc, axis=1).max() <= LIMITS.a_max * (1 + 1e-9)
    jerk = np.linalg.norm(np.diff(acc, axis=0), axis=1) / np.diff(t)
    assert jerk.max() <= LIMITS.j_max * (1 + 1e-6)
    assert np.array_equal(traj.positions([0.0])[0], pts[0]) and np.array_equal(traj.positions([traj.duration])[0], pts[-1])


def test_with_no_room_the_corner_stops_exactly_as_rest_to_rest():
    pts, _ = _bend(90, inner=False)
    walls = np.array([[-11, 1e-7, -1, -1e-7, 11, 1], [1e-7, -11, -1, 11, -1e-7, 1],   # hug both sides
                      [-11, -11, -1, -1e-7, -1e-7, 1], [1e-7, 1e-7, -1, 11, 11, 1]])
    traj = time_blended(pts, LIMITS, build_tree(walls), BOUNDARY)
    assert traj.blended == [] and traj.stopped == [1]
    assert traj.duration == pytest.approx(time_polyline(pts, LIMITS).duration, abs=1e-9)
    t, pos, *_ = _dense(traj)
    assert np.all(segments_free(_world(walls), pos[:-1], pos[1:]))


def _world(boxes):
    return maps.Map(boundary=BOUNDARY, blocks=boxes)


def test_forced_stops_are_honoured():
    pts, boxes = _bend(30, inner=True)
    traj = time_blended(pts, LIMITS, build_tree(boxes), BOUNDARY, force_stop=frozenset({1}))
    assert traj.blended == [] and traj.duration == pytest.approx(traj.rest_to_rest_s, abs=1e-9)


def test_enclosure_holds_the_motion_where_ruckig_extrema_do_not():
    """Random 2- and 3-DoF moves with non-zero end accelerations: the enclosure box holds a
    dense sampling every time (ruckig 0.19's position_extrema misreport some of these)."""
    rng = np.random.default_rng(3)
    for trial in range(200):
        k = 2 + trial % 2
        r = 1 / np.sqrt(k)
        start, end = rng.normal(0, 0.3, k), rng.normal(0, 0.3, k)
        v0, v1 = rng.uniform(-1, 1, k) * LIMITS.v_max * r, rng.uniform(-1, 1, k) * LIMITS.v_max * r
        a1 = rng.uniform(-1, 1, k) * LIMITS.a_max * r
        traj = _frame_move(start, v0, end, v1, LIMITS, a1=a1)
        if traj is None:
            continue
        axes = np.linalg.qr(rng.normal(size=(3, 3)))[0][:k]
        origin = rng.normal(size=3)
        box = enclosure(traj, axes, origin, LIMITS.j_max * r)
        ts = np.linspace(0, traj.duration, 3000)
        q = np.array([traj.at_time(float(t))[0] for t in ts])
        world = origin + q @ axes
        assert np.all(world >= box[:3] - 1e-12) and np.all(world <= box[3:] + 1e-12)


def test_grown_boxes_are_free_and_hold_their_seed():
    rng = np.random.default_rng(5)
    lo = rng.uniform(0, 10, (300, 3))
    boxes = np.hstack([lo, lo + rng.uniform(0.1, 1.0, (300, 3))])
    tree = build_tree(boxes)
    boundary = np.array([0, 0, 0, 11, 11, 11.0])
    grown = 0
    for _ in range(100):
        p = rng.uniform(0, 11, 3)
        box = grow_box(tree, boundary, p, prefer=rng.normal(size=3))
        inside = np.any(np.all(boxes[:, :3] <= p, axis=1) & np.all(boxes[:, 3:] >= p, axis=1))
        if inside:
            assert box is None
            continue
        grown += 1
        assert np.all(box[:3] <= p) and np.all(box[3:] >= p)
        assert box_free(boxes, box[:3], box[3:]) and np.all(box[:3] >= 0) and np.all(box[3:] <= 11)
    assert grown > 20


@pytest.mark.parametrize("name", ["room", "window", "single_cube"])
def test_bundled_paths_blend_never_slower_and_stay_free(name):
    m = maps.load_map(name)
    problem = Problem(m, *maps.scenario(name))
    result = registry.make_planner("astar").solve(problem)
    checker = problem.checker()
    traj = time_blended(result.path, LIMITS, checker.tree, checker.boundary)
    assert traj.duration <= traj.rest_to_rest_s + 1e-9
    t, pos = traj.sample(0.005)
    assert np.all(segments_free(m, pos[:-1], pos[1:]))
    assert distance_to_boxes(pos, build_tree(m.blocks)).min() >= problem.clearance * (1 - 1e-6)
    assert np.all(traj.corridor_violation(t, pos) == 0)


def test_the_corridor_boxes_hold_the_certificates_and_are_free():
    pts, boxes = _bend(30, inner=True)
    traj = time_blended(pts, LIMITS, build_tree(boxes), BOUNDARY)
    loops = [p for p in traj.pieces if p.kind == "loop"]
    assert len(traj.corridor) == len(loops) > 0
    for piece, grown in zip(loops, traj.corridor):
        assert np.all(grown[:3] <= piece.box[:3]) and np.all(grown[3:] >= piece.box[3:])
        assert box_free(boxes, grown[:3], grown[3:])
        assert np.all(grown[3:] - grown[:3] > piece.box[3:] - piece.box[:3])   # it grew
