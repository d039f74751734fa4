"""Blended execution: certified fillets round moved vertices, never slower than stopping,
limits as norms."""
import math

import numpy as np
import pytest

import maps
from planners import registry
from planners.collision import segments_free, segments_free_tree
from planners.corridor import grow_box
from planners.geometry.boxtree import build_tree, distance_to_boxes
from planners.problem import InvalidProblem, Problem
from sim.bench.execution import helix
from sim.motion.blend import _line, _straight_estimate, time_blended
from sim.motion.fillet import Fillet, FilletMotion, place
from sim.motion.trajectory import Limits, lower_bound_s, polyline_deviation, time_polyline

LIMITS = Limits()
BOUNDARY = np.array([-20, -20, -20, 20, 20, 20.0])


def boxes_free(obstacles: np.ndarray, boxes: np.ndarray) -> bool:
    """The plain test: none of the closed ``boxes`` (M, 6) meets any closed ``obstacles`` (N, 6)."""
    if not len(obstacles) or not len(boxes):
        return True
    meet = np.all(obstacles[None, :, :3] <= boxes[:, None, 3:], axis=2) & \
        np.all(obstacles[None, :, 3:] >= boxes[:, None, :3], axis=2)
    return not bool(meet.any())


def box_free(boxes: np.ndarray, lo, hi) -> bool:
    """The closed box [lo, hi] meets none of ``boxes``, by the plain test."""
    return boxes_free(boxes, np.concatenate([lo, hi])[None, :])


def _bend(angle_deg: float):
    """A bend turning by ``angle_deg`` round a box hugging the inside of the turn at the vertex,
    as on a shortest path."""
    a = np.radians(angle_deg)
    pts = np.array([[-10, 0, 0], [0, 0, 0], [10 * np.cos(a), 10 * np.sin(a), 0]])
    boxes = np.array([[-5, 1e-7, -1, -1e-7, 5, 1.0]])
    return pts, boxes


def _dense(traj, n=6000):
    t = np.linspace(0, traj.duration, n)
    return t, *traj.states(t)


def _check_motion(traj, boxes, pts):
    """Free of ``boxes``, inside its certificates, within the limits as norms, exact ends."""
    t, pos, vel, acc = _dense(traj)
    assert distance_to_boxes(pos, boxes).min() > 0
    assert np.all(segments_free(maps.Map(boundary=BOUNDARY, blocks=boxes), pos[:-1], pos[1:]))
    assert np.all(traj.corridor_violation(t, pos) == 0)
    for box in traj.corridor:
        assert box_free(boxes, box[:3], box[3:])
    assert np.linalg.norm(vel, axis=1).max() <= LIMITS.v_max * (1 + 1e-9)
    assert np.linalg.norm(acc, axis=1).max() <= LIMITS.a_max * (1 + 1e-9)
    jerk = np.linalg.norm(np.diff(acc, axis=0), axis=1) / np.diff(t)
    assert jerk.max() <= LIMITS.j_max * (1 + 1e-6)
    assert np.array_equal(traj.positions([0.0])[0], pts[0]) and np.array_equal(traj.positions([traj.duration])[0], pts[-1])
    # continuous motion: no jumps in position or velocity between samples
    step = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    assert step.max() <= LIMITS.v_max * np.diff(t).max() * (1 + 1e-6)


@pytest.mark.parametrize("angle", [30, 45, 90])
def test_a_hugged_bend_is_passed_faster_than_stopping_and_never_cuts_inside(angle):
    pts, boxes = _bend(angle)
    traj = time_blended(pts, LIMITS, build_tree(boxes), BOUNDARY)
    assert traj.blended == [1] and traj.duration < traj.rest_to_rest_s - 0.3
    assert not np.array_equal(traj.vertices[1], pts[1])      # the vertex moved out to make room
    _check_motion(traj, boxes, pts)


def test_a_hairpin_round_a_thin_wall_widens_and_blends():
    """Up one lane, round the end of a thin wall, down the next (as on monza)."""
    wall = np.array([[0.0, -10, -1, 0.1, 0.0, 1]])
    outer = np.array([[-1.1, -10, -1, -1.0, 1.2, 1], [1.1, -10, -1, 1.2, 1.2, 1], [-1.1, 1.1, -1, 1.2, 1.2, 1]])
    boxes = np.vstack([wall, outer])
    pts = np.array([[-0.01, -9, 0], [-0.01, 0.01, 0], [0.11, 0.01, 0], [0.11, -9, 0]])
    traj = time_blended(pts, LIMITS, build_tree(boxes), BOUNDARY)
    assert traj.blended == [1, 2] and traj.duration < traj.rest_to_rest_s
    _check_motion(traj, boxes, pts)


def test_with_no_room_the_corner_stops_exactly_as_rest_to_rest():
    a = np.radians(90)
    pts = np.array([[-10, 0, 0], [0, 0, 0], [10 * np.cos(a), 10 * np.sin(a), 0]])
    walls = np.array([[-11, 1e-7, -1, -1e-7, 11, 1], [1e-7, -11, -1, 11, -1e-7, 1],   # hug both sides
                      [-11, -11, -1, -1e-7, -1e-7, 1], [1e-7, 1e-7, -1, 11, 11, 1]])
    traj = time_blended(pts, LIMITS, build_tree(walls), BOUNDARY)
    assert traj.blended == [] and traj.stopped == [1]
    assert traj.duration == pytest.approx(time_polyline(pts, LIMITS).duration, abs=1e-9)
    t, pos, *_ = _dense(traj)
    assert np.all(segments_free(maps.Map(boundary=BOUNDARY, blocks=walls), pos[:-1], pos[1:]))
    assert np.abs(pos[:, 2]).max() == 0 and np.all(np.isclose(pos[:, 0], 0) | np.isclose(pos[:, 1], 0))


def test_forced_stops_are_honoured_unmoved():
    pts, boxes = _bend(45)
    traj = time_blended(pts, LIMITS, build_tree(boxes), BOUNDARY, force_stop=frozenset({1}))
    assert traj.blended == [] and traj.duration == pytest.approx(traj.rest_to_rest_s, abs=1e-9)
    assert np.array_equal(traj.vertices, pts)


@pytest.mark.parametrize("speed", [2.0, 1.3, 0.6, 0.2])
def test_fillets_keep_the_limits_as_norms_and_meet_their_segments(speed):
    for turn in np.radians([1, 20, 60, 90, 120, 169]):
        f = Fillet.make(float(turn), speed, LIMITS)
        n = 40001
        sig = np.linspace(0, f.length, n)
        p, tan, nor = f.local(sig)
        h = f.length / (n - 1)
        np.testing.assert_allclose(np.diff(p, axis=0) / h, (tan[1:] + tan[:-1]) / 2, atol=1e-6)
        acc = speed ** 2 * nor
        assert np.linalg.norm(acc, axis=1).max() <= LIMITS.a_max
        jerk = np.linalg.norm(np.diff(acc, axis=0), axis=1) / (h / speed)
        assert jerk.max() <= LIMITS.j_max * (1 + 1e-4)
        assert np.linalg.norm(acc[[0, -1]], axis=1).max() < 1e-12       # 0 where it meets its straights
        assert math.atan2(tan[-1, 1], tan[-1, 0]) == pytest.approx(turn, abs=1e-9)
        # the end lies on the outgoing line, the tangent distance from the vertex
        vertex = np.array([f.tangent_m, 0.0])
        np.testing.assert_allclose(p[-1], vertex + f.tangent_m * np.array([np.cos(turn), np.sin(turn)]), atol=1e-9)


def test_chord_boxes_hold_the_curve_at_every_step():
    rng = np.random.default_rng(7)
    for _ in range(60):
        turn = rng.uniform(0.05, 2.9)
        speed = rng.uniform(0.15, 2.0)
        e = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        motion = FilletMotion(Fillet.make(turn, speed, LIMITS), rng.normal(size=3), e[0], e[1])
        pos = motion.states(np.linspace(0, motion.duration, 5000))[0]
        for step in (0.2, 0.05, 0.0125):
            boxes = motion.chord_boxes(step)
            inside = np.all((pos[:, None, :] >= boxes[None, :, :3]) & (pos[:, None, :] <= boxes[None, :, 3:]), axis=2)
            assert inside.any(axis=1).all()


def test_place_refuses_a_fillet_longer_than_its_segments():
    prev, vertex, nxt = np.array([-0.1, 0, 0]), np.zeros(3), np.array([0, 5.0, 0])
    assert place(2.0, prev, vertex, nxt, LIMITS) is None
    assert place(0.3, prev, vertex, nxt, LIMITS) is not None


def test_the_straight_estimate_is_ruckigs_time():
    rng = np.random.default_rng(11)
    length = rng.uniform(0.01, 12, 400)
    v0, v1 = rng.uniform(0, 2, 400), rng.uniform(0, 2, 400)
    est = _straight_estimate(length, v0, v1, LIMITS)
    compared = 0
    for i in range(400):
        move = _line(float(length[i]), float(v0[i]), float(v1[i]), LIMITS)
        if move is None:
            assert not np.isfinite(est[i])
        elif np.isfinite(est[i]):
            assert est[i] == pytest.approx(move.duration, abs=1e-6)
            compared += 1
        else:   # the estimate only knows monotone speed changes; ruckig may undershoot (even back up)
            speeds = [move.at_time(float(t))[1][0] for t in np.linspace(0, move.duration, 400)]
            assert min(speeds) < min(v0[i], v1[i]) - 1e-6
    assert compared > 300


@pytest.mark.parametrize("name", ["room", "window", "flappy_bird"])
def test_bundled_paths_blend_never_slower_and_stay_free(name):
    m = maps.load_map(name)
    problem = Problem(m, *maps.scenario(name))
    result = registry.make_planner("astar").solve(problem)
    checker = problem.checker()
    traj = time_blended(result.path, LIMITS, checker.tree, checker.boundary)
    assert traj.duration <= traj.rest_to_rest_s + 1e-9 and traj.blended
    t, pos = traj.sample(0.005)
    assert np.all(segments_free(m, pos[:-1], pos[1:]))
    assert distance_to_boxes(pos, build_tree(m.blocks)).min() >= problem.clearance * (1 - 1e-6)
    assert np.all(traj.corridor_violation(t, pos) == 0)
    moved = traj.vertices            # the moved polyline is free of the boxes inflated by the clearance
    assert np.all(segments_free_tree(checker.boundary, checker.tree, moved[:-1], moved[1:]))


def test_the_blend_plot_is_written(tmp_path):
    from PIL import Image

    from sim.views.plot import plot_blend

    pts, boxes = _bend(90)
    traj = time_blended(pts, LIMITS, build_tree(boxes), BOUNDARY)
    out = tmp_path / "blend.png"
    plot_blend(maps.Map(boundary=BOUNDARY, blocks=boxes), traj, out, view="xy", title="bend")
    img = np.asarray(Image.open(out).convert("RGB")).astype(float)
    assert img.shape[0] > 200 and img.std() > 10


def test_grown_boxes_are_free_and_hold_their_seed():
    rng = np.random.default_rng(5)
    lo = rng.uniform(0, 10, (300, 3))
    boxes = np.hstack([lo, lo + rng.uniform(0.1, 1.0, (300, 3))])
    tree = build_tree(boxes)
    boundary = np.array([0, 0, 0, 11, 11, 11.0])
    grown = 0
    for _ in range(100):
        p = rng.uniform(0, 11, 3)
        box = grow_box(tree, boundary, p)
        inside = np.any(np.all(boxes[:, :3] <= p, axis=1) & np.all(boxes[:, 3:] >= p, axis=1))
        if inside:
            assert box is None
            continue
        grown += 1
        assert np.all(box[:3] <= p) and np.all(box[3:] >= p)
        assert box_free(boxes, box[:3], box[3:]) and np.all(box[:3] >= 0) and np.all(box[3:] <= 11)
    assert grown > 20


def _grown_by_comparing_every_box(boxes, boundary, p, reach=2.0, step=0.25, gap=1e-9):
    """grow_box's growth written plainly: every box within reach compared at every round."""
    lo, hi = p.copy(), p.copy()
    cap_lo, cap_hi = np.maximum(boundary[:3], lo - reach), np.minimum(boundary[3:], hi + reach)
    near = boxes[np.all(boxes[:, :3] <= cap_hi, axis=1) & np.all(boxes[:, 3:] >= cap_lo, axis=1)]
    growing = True
    while growing:
        growing = False
        for a in range(3):
            o = [(a + 1) % 3, (a + 2) % 3]
            across = np.all(near[:, o] <= hi[o], axis=1) & np.all(near[:, [k + 3 for k in o]] >= lo[o], axis=1)
            ahead = near[across & (near[:, a] > hi[a]), a]
            behind = near[across & (near[:, a + 3] < lo[a]), a + 3]
            new = min(hi[a] + step, cap_hi[a], (ahead.min() if len(ahead) else np.inf) - gap)
            if new > hi[a]:
                hi[a], growing = new, True
            new = max(lo[a] - step, cap_lo[a], (behind.max() if len(behind) else -np.inf) + gap)
            if new < lo[a]:
                lo[a], growing = new, True
    return np.concatenate([lo, hi])


def test_a_box_grows_as_comparing_every_box_within_reach_would_grow_it():
    """Each face asks the tree only for the slab it could cross in a round: the same box as
    comparing every box within reach, among dust and among large boxes."""
    rng = np.random.default_rng(8)
    boundary = np.array([0, 0, 0, 10, 10, 10.0])
    checked = 0
    for size in (0.02, 0.4):
        lo = rng.uniform(0, 10, (2000, 3))
        boxes = np.hstack([lo, lo + rng.exponential(size, lo.shape)])
        tree = build_tree(boxes)
        for _ in range(40):
            p = rng.uniform(0, 10, 3)
            box = grow_box(tree, boundary, p)
            if box is None:
                continue
            checked += 1
            assert np.array_equal(box, _grown_by_comparing_every_box(boxes, boundary, p))
    assert checked > 40


def test_the_corridor_holds_every_fillet_and_is_free():
    pts, boxes = _bend(90)
    traj = time_blended(pts, LIMITS, build_tree(boxes), BOUNDARY)
    corridor = np.array(traj.corridor)
    assert len(corridor) > 0
    for box in corridor:
        assert box_free(boxes, box[:3], box[3:])
    for piece in traj.pieces:
        if piece.kind != "curve":
            continue
        pos = piece.traj.states(np.linspace(0, piece.duration, 2000))[0]
        inside = np.all((pos[:, None, :] >= corridor[None, :, :3]) & (pos[:, None, :] <= corridor[None, :, 3:]), axis=2)
        assert inside.any(axis=1).all()
        # each grown box holds a certificate box and is larger than it
        for cert in piece.boxes:
            holds = np.all(corridor[:, :3] <= cert[:3], axis=1) & np.all(corridor[:, 3:] >= cert[3:], axis=1)
            assert holds.any()
    assert np.all(corridor[:, 3:] - corridor[:, :3] > 0.1)


def test_random_worlds_blend_free_within_limits_and_never_slower():
    """Held-out style: random box worlds and endpoints, A* and Bi-RRT paths."""
    rng = np.random.default_rng(42)
    checked = 0
    for trial in range(24):
        n = int(rng.integers(5, 60))
        lo = np.column_stack([rng.uniform(0, 10, (n, 2)), rng.uniform(0, 3, n)])
        boundary = np.array([0, 0, 0, 10, 10, 4.0])
        boxes = np.minimum(np.hstack([lo, lo + rng.uniform(0.2, 3, (n, 3))]), np.tile(boundary[3:], 2))
        m = maps.Map(boundary=boundary, blocks=boxes)
        start, goal = rng.uniform([0, 0, 0], [10, 10, 4], (2, 3))
        try:
            problem = Problem(m, start, goal)
        except InvalidProblem:    # an endpoint inside a box
            continue
        result = registry.make_planner("astar" if trial % 2 else "birrt").solve(problem, rng=np.random.default_rng(trial))
        if not result.ok:
            continue
        checker = problem.checker()
        traj = time_blended(result.path, LIMITS, checker.tree, checker.boundary)
        t, pos, vel, acc = _dense(traj, 3000)
        assert np.all(segments_free(m, pos[:-1], pos[1:]))
        assert distance_to_boxes(pos, build_tree(boxes)).min() >= problem.clearance * (1 - 1e-6)
        assert np.all(traj.corridor_violation(t, pos) == 0)
        assert traj.duration <= traj.rest_to_rest_s + 1e-9
        assert np.linalg.norm(vel, axis=1).max() <= LIMITS.v_max * (1 + 1e-9)
        assert np.linalg.norm(acc, axis=1).max() <= LIMITS.a_max * (1 + 1e-9)
        checked += 1
    assert checked >= 10


HELIX_PILLAR = np.array([[-2.0, -2, 0, 2, 2, 5]])    # its corners 0.17 m inside the helix
HELIX_BOUNDARY = np.array([-4.0, -4, 0, 4, 4, 5])


def test_a_dense_helix_is_blended_near_its_lower_bound_and_certified():
    """2,000 vertices every 2 cm (a user's curve, sampled): flown at about the speed its
    curvature allows, not corner by corner (it stopped at each of the 1,998 under the cap)."""
    pts = helix(2000)
    assert np.all(segments_free(maps.Map(boundary=HELIX_BOUNDARY, blocks=HELIX_PILLAR), pts[:-1], pts[1:]))
    traj = time_blended(pts, LIMITS, build_tree(HELIX_PILLAR), HELIX_BOUNDARY)
    bound = lower_bound_s(float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()), LIMITS)
    assert traj.duration <= 1.3 * bound and traj.stopped == []
    assert 3 <= len(traj.searched) < 100            # searched as the corners of its chords
    t, pos, vel, acc = _dense(traj, 20000)
    assert distance_to_boxes(pos, build_tree(HELIX_PILLAR)).min() > 0
    assert np.all(traj.corridor_violation(t, pos) == 0)
    assert np.linalg.norm(vel, axis=1).max() <= LIMITS.v_max * (1 + 1e-9)
    assert np.linalg.norm(acc, axis=1).max() <= LIMITS.a_max * (1 + 1e-9)
    assert polyline_deviation(pos, pts).max() < 0.5       # it follows the curve, within its chords' moves


@pytest.mark.slow
def test_raising_v_max_never_slows_a_dense_helix():
    pts = helix(2000)
    tree = build_tree(HELIX_PILLAR)
    durations = [time_blended(pts, Limits(v_max=v), tree, HELIX_BOUNDARY).duration for v in (0.5, 1.0, 1.7, 2.0, 3.0, 6.0)]
    assert all(b <= a * (1 + 1e-12) for a, b in zip(durations, durations[1:])), durations


def test_boxes_all_free_is_the_exact_closed_overlap_test():
    """The compiled test against the plain one: every query box inside the boundary and meeting
    no obstacle (closed boxes: a shared face is a meeting), on random worlds."""
    from planners.corridor import boxes_all_free

    rng = np.random.default_rng(9)
    agree = {True: 0, False: 0}
    for n in (1, 30, 3000):
        lo = np.round(rng.uniform(0, 10, (n, 3)), 1)
        obstacles = np.hstack([lo, lo + np.round(rng.uniform(0.1, 1.0, (n, 3)), 1)])
        tree = build_tree(obstacles)
        boundary = np.array([0, 0, 0, 11, 11, 11.0])
        for _ in range(300):
            q = np.round(rng.uniform(-0.5, 11, (int(rng.integers(1, 4)), 3)), 1)
            boxes = np.hstack([q, q + np.round(rng.uniform(0, 0.6, q.shape), 1)])
            inside = not (np.any(boxes[:, :3] < boundary[:3]) or np.any(boxes[:, 3:] > boundary[3:]))
            want = inside and boxes_free(obstacles, boxes)
            assert boxes_all_free(tree, boundary, boxes) == want
            agree[want] += 1
    assert min(agree.values()) > 100      # both answers were tested, shared faces among them (0.1 m grid)
