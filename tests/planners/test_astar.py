import heapq
import itertools
import math

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

import maps
from planners import collision
from planners.astar import AStar, AStarParams
from planners.collision import BoxChecker
from planners.geometry.lattice import build_lattice
from planners.problem import Deadline, InvalidProblem, Problem, ResourceLimit, Status
from planners.smoothing import SmoothingParams

RAW = SmoothingParams(enabled=False)


def dijkstra_cost(checker, lat, start, goal, r):
    """scipy's Dijkstra over the same lattice, every edge checked with planners.collision: an
    oracle that shares no search code with ours."""
    axes, shape = lat.axes, lat.shape
    blocked = lat.blocked.reshape(shape)
    free_nodes = [(i, j, k) for i in range(1, shape[0] - 1) for j in range(1, shape[1] - 1)
                  for k in range(1, shape[2] - 1) if not blocked[i, j, k]]
    index = {n: i for i, n in enumerate(free_nodes)}
    points = np.array([[axes[0][i], axes[1][j], axes[2][k]] for i, j, k in free_nodes]).reshape(-1, 3)
    s_id, g_id = len(free_nodes), len(free_nodes) + 1
    rows, cols, weights = [], [], []

    def edge(a, b, pa, pb):
        if checker.segment_free(pa, pb):
            rows.append(a), cols.append(b), weights.append(float(np.linalg.norm(pb - pa)))

    for n, a in index.items():
        for d in itertools.product((-1, 0, 1), repeat=3):
            m = (n[0] + d[0], n[1] + d[1], n[2] + d[2])
            if d != (0, 0, 0) and m in index:
                edge(a, index[m], points[a], points[index[m]])
    # start and goal join the free lattice points of the 3x3x3 block around them (indices within
    # 1 of the first lattice coordinate >= theirs) that they see
    for end, e_id in ((start, s_id), (goal, g_id)):
        idx = [int(np.clip(np.searchsorted(ax, c), 1, len(ax) - 2)) for ax, c in zip(axes, end)]
        for n, a in index.items():
            if all(abs(n[k] - idx[k]) <= 1 for k in range(3)):
                edge(e_id, a, end, points[a]) if e_id == s_id else edge(a, e_id, points[a], end)
    graph = csr_matrix((weights, (rows, cols)), shape=(len(free_nodes) + 2,) * 2)
    return float(dijkstra(graph, directed=True, indices=s_id)[g_id])


def small_maps():
    rng = np.random.default_rng(11)
    out = []
    for _ in range(4):
        c = rng.uniform(0.5, 3.0, (6, 3))
        blocks = np.hstack([c, c + rng.uniform(0.1, 1.2, (6, 3))])
        blocks = np.vstack([blocks, [1.6, 1.6, 0, 2.4, 2.4, 2]])  # so the straight line is blocked
        out.append(maps.Map(boundary=[0, 0, 0, 4, 4, 2], blocks=blocks))
    # a thin wall off the lattice with a gap
    out.append(maps.Map(boundary=[0, 0, 0, 4, 4, 2],
                        blocks=[[1.93, 0, 0, 1.97, 4, 1.45], [1.93, 0, 1.55, 1.97, 4, 2]]))
    return out


def small_problem(k):
    """Small map k with a start and goal the straight line between which is blocked."""
    m = small_maps()[k]
    start, goal = np.array([0.1, 0.1, 0.2]), np.array([3.9, 3.8, 1.7])
    problem = Problem(m, start, goal, clearance=0.02)
    checker = problem.checker()
    if checker.segment_free(start, goal):
        pytest.skip("straight line free")
    return m, start, goal, problem, checker


@pytest.mark.parametrize("k", range(5))
def test_w1_matches_dijkstra_and_weight_bound(k):
    """The single-resolution search (coarse factor 1) is optimal on its lattice at w = 1 and
    within w of it otherwise."""
    m, start, goal, problem, checker = small_problem(k)
    r = 0.25
    res1 = AStar(AStarParams(weight=1, resolution_m=r, coarse_factor=1, smoothing=RAW)).solve(problem)
    assert res1.ok
    lat = build_lattice(checker.boundary, checker.boxes, r)
    ref = dijkstra_cost(checker, lat, start, goal, r)
    assert res1.length == pytest.approx(ref, rel=1e-9)
    assert np.all(collision.segments_free(m, res1.path[:-1], res1.path[1:]))
    for w in (1.5, 2.0, 5.0):
        rw = AStar(AStarParams(weight=w, resolution_m=r, coarse_factor=1, smoothing=RAW)).solve(problem)
        assert rw.ok and rw.length <= w * res1.length + 1e-9
        assert np.all(collision.segments_free(m, rw.path[:-1], rw.path[1:]))


@pytest.mark.parametrize("k", range(5))
@pytest.mark.parametrize("w", (1.0, 2.0))
@pytest.mark.parametrize("any_angle", (False, True))
def test_coarse_to_fine_bound_is_on_the_lattice_it_used(k, w, any_angle):
    """The coarse-to-fine search's path costs at most w times the optimum of the lattice that
    produced it (the one its stats name), and its statistics name every lattice it searched. By
    the lattice metric it costs no less than that optimum; any-angle (the default) it may cost less."""
    from planners.geometry.lattice import gap_lattice

    m, start, goal, problem, checker = small_problem(k)
    r = 0.1
    res = AStar(AStarParams(weight=w, resolution_m=r, coarse_factor=4, smoothing=RAW,
                            any_angle=any_angle)).solve(problem)
    assert res.ok and np.all(collision.segments_free(m, res.path[:-1], res.path[1:]))
    extra = res.stats.extra
    spacing = extra["lattice_spacing_m"]
    assert extra["level_spacings_m"][0] == pytest.approx(0.4) and extra["level_spacings_m"][-1] == spacing
    assert len(extra["level_expansions"]) == len(extra["level_spacings_m"])
    # a shifted coarse lattice searched for an alternative route counts in the total too
    assert sum(extra["level_expansions"]) + extra.get("alternative_expansions", 0) == res.stats.expansions > 0
    if extra["lattice_planes"]:
        lat, planes = gap_lattice(checker.boundary, checker.boxes, spacing)
        assert planes == extra["lattice_planes"]
    else:
        lat = build_lattice(checker.boundary, checker.boxes, spacing)
    ref = dijkstra_cost(checker, lat, start, goal, spacing)
    assert res.length <= w * ref * (1 + 1e-9)
    assert any_angle or ref <= res.length


@pytest.mark.parametrize("k", range(5))
def test_uneven_lattice_matches_dijkstra(k):
    """Extra lattice planes (as Bi-RRT's lead puts through narrow openings): each edge costs its
    own length, and the search still finds the shortest lattice route."""
    from planners.geometry.lattice import narrow_gaps
    from planners.problem import Stats

    m, start, goal, problem, checker = small_problem(k)
    r = 0.5
    extra = [np.concatenate([g, [1.23, 2.71]]) for g in narrow_gaps(checker.boundary, checker.boxes, r)]
    lat = build_lattice(checker.boundary, checker.boxes, r, extra=extra)
    even = build_lattice(checker.boundary, checker.boxes, r)
    assert all(len(ax) > len(even.axes[a]) for a, ax in enumerate(lat.axes))
    res = AStar(AStarParams(smoothing=RAW)).search_lattice(problem, checker, lat, Deadline(10), Stats(), None)
    ref = dijkstra_cost(checker, lat, start, goal, r)
    if not math.isfinite(ref):
        assert res.status == Status.NO_PATH
        return
    assert res.ok and np.linalg.norm(np.diff(res.path, axis=0), axis=1).sum() == pytest.approx(ref, rel=1e-9)
    assert np.all(collision.segments_free(m, res.path[:-1], res.path[1:]))


def test_thin_off_lattice_wall_is_never_crossed():
    # walls 0.04 thick between lattice planes: every edge crossing them joins two free points
    m = maps.Map(boundary=[0, 0, 0, 4, 4, 1], blocks=[[1.93, 0, 0, 1.97, 3.0, 1], [1.93, 3.2, 0, 1.97, 4, 1]])
    problem = Problem(m, [0.5, 0.5, 0.5], [3.5, 0.5, 0.5], clearance=0.0)
    res = AStar(AStarParams(resolution_m=0.1, smoothing=RAW)).solve(problem)
    assert res.ok
    assert np.all(collision.segments_free(m, res.path[:-1], res.path[1:]))
    assert res.path[:, 1].max() > 3.0  # it went round through the gap
    assert np.array_equal(res.path[0], problem.start) and np.array_equal(res.path[-1], problem.goal)


def test_enclosed_goal_is_no_path():
    cage = [[2, 2, 0, 3, 2.1, 1], [2, 2.9, 0, 3, 3, 1], [2, 2, 0, 2.1, 3, 1], [2.9, 2, 0, 3, 3, 1],
            [2, 2, 0.9, 3, 3, 1], [2, 2, 0, 3, 3, 0.1]]
    m = maps.Map(boundary=[0, 0, 0, 4, 4, 1], blocks=cage)
    problem = Problem(m, [0.5, 0.5, 0.5], [2.5, 2.5, 0.5])
    res = AStar(AStarParams(resolution_m=0.1)).solve(problem)
    assert res.status is Status.NO_PATH and len(res.path) == 0 and not res.ok
    assert res.stats.extra["message"].startswith(
        f"searched all {res.stats.extra['level_expansions'][-1]} lattice points reachable from the start without "
        "reaching the goal (0.1 m lattice, the finest; 0.01 m clearance)")
    assert "blocked_end" not in res.stats.extra


def test_an_end_that_sees_no_lattice_point_is_named():
    """A start in a pocket narrower than the lattice: no node is visible from it on any level."""
    pocket = [[0.95, 0, 0, 1.0, 2, 1], [1.05, 0, 0, 1.1, 2, 1], [0.95, 0, 0, 1.1, 2, 0.4], [0.95, 0, 0.6, 1.1, 2, 1],
              [0.95, 0, 0, 1.1, 0.9, 1], [0.95, 1.1, 0, 1.1, 2, 1]]
    m = maps.Map(boundary=[0, 0, 0, 2, 2, 1], blocks=pocket)
    res = AStar(AStarParams(resolution_m=0.1)).solve(Problem(m, [1.025, 1.0, 0.5], [1.5, 1.5, 0.5]))
    assert res.status is Status.NO_PATH
    assert res.stats.extra["message"].startswith("no lattice point is visible from the start (0.1 m lattice")


@pytest.mark.parametrize("coarse_factor,limit_s", [(1, 0.3), (4, 0.002)])
def test_timeout_is_reported_quickly(coarse_factor, limit_s):
    """The single-resolution search needs about 0.4 s on the maze, the default about 15 ms."""
    m = maps.load_map("maze")
    s, g = maps.scenario("maze")
    problem = Problem(m, s, g, time_limit_s=limit_s)
    res = AStar(AStarParams(resolution_m=0.1, coarse_factor=coarse_factor, expansions_per_slice=2000)).solve(problem)
    assert res.status is Status.TIMEOUT and len(res.path) == 0
    assert res.plan_time_s < limit_s * 1.1 + 0.1


def test_oversized_grid_is_refused_before_allocation():
    m = maps.load_map("maze")
    s, g = maps.scenario("maze")
    with pytest.raises(ResourceLimit, match="GB"):
        AStar(AStarParams(resolution_m=0.001)).solve(Problem(m, s, g))


def test_bad_params_and_problems():
    with pytest.raises(ValueError):
        AStarParams(weight=0.5)
    with pytest.raises(ValueError):
        AStarParams(resolution_m=0)
    m = maps.load_map("room")
    with pytest.raises(InvalidProblem, match="outside"):
        Problem(m, [-1, 5, 1], [9, 7, 1.5])
    with pytest.raises(InvalidProblem, match="inside or touching"):
        Problem(m, [0.05, 5, 1], [9, 7, 1.5])
    with pytest.raises(InvalidProblem, match="clearance"):
        Problem(m, [0.105, 5, 1], [9, 7, 1.5], clearance=0.01)
    with pytest.raises(InvalidProblem, match="finite"):
        Problem(m, [float("nan"), 5, 1], [9, 7, 1.5])


@pytest.mark.parametrize("name", maps.names())
def test_seed_maps_default_settings(name):
    m = maps.load_map(name)
    s, g = maps.scenario(name)
    res = AStar().solve(Problem(m, s, g))
    assert res.ok
    assert np.array_equal(res.path[0], s) and np.array_equal(res.path[-1], g)
    assert np.all(collision.segments_free(m, res.path[:-1], res.path[1:]))
    assert np.all(BoxChecker(m, 0.01).segments_free(res.path[:-1], res.path[1:]))
    assert res.length <= res.stats.raw_length + 1e-9


def test_injected_checker_is_the_one_used():
    free = maps.Map(boundary=[0, 0, 0, 4, 4, 1], blocks=np.zeros((0, 6)))
    walled = maps.Map(boundary=[0, 0, 0, 4, 4, 1], blocks=[[1.9, -1, -1, 2.1, 5, 2]])
    problem = Problem(free, [0.5, 0.5, 0.5], [3, 3, 0.5])
    res = AStar().solve(problem, checker=BoxChecker(walled, 0.0))
    assert res.status is Status.NO_PATH


def cluttered_map(tmp_path):
    """300 random boxes, plus a 3 cm wall off the lattice with a 15 cm opening."""
    rng = np.random.default_rng(7)
    lines = ["boundary 0 0 0 10 4 3"]
    for _ in range(300):
        c = rng.uniform([0, 0, 0], [10, 4, 3])
        if abs(c[0] - 5) < 0.6 or np.linalg.norm(c[:2] - [0.5, 2]) < 0.6 or np.linalg.norm(c[:2] - [9.5, 2]) < 0.6:
            continue
        d = rng.uniform(0.05, 0.3, 3)
        lines.append("block " + " ".join(f"{v:.4f}" for v in (*c, *(c + d))))
    lines.append("block 4.97 0 0 5.0 2.02 3")
    lines.append("block 4.97 2.17 0 5.0 4 3")
    path = tmp_path / "cluttered.txt"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_hundreds_of_boxes_thin_wall_narrow_opening(tmp_path):
    from planners.birrt import BiRRT
    m = maps.load_map(cluttered_map(tmp_path))
    assert len(m.blocks) > 200
    problem = Problem(m, [0.5, 2.0, 1.5], [9.5, 2.0, 1.5])
    for planner, kw in ((AStar(), {}), (BiRRT(), {"rng": np.random.default_rng(0)})):
        res = planner.solve(problem, **kw)
        assert res.ok, (planner.name, res.status)
        assert np.all(collision.segments_free(m, res.path[:-1], res.path[1:]))
        crossing = np.flatnonzero(np.diff(np.sign(res.path[:, 0] - 4.985)) != 0)
        assert len(crossing) >= 1
        for i in crossing:  # the wall is crossed through the opening
            a, b = res.path[i], res.path[i + 1]
            t = (4.985 - a[0]) / (b[0] - a[0])
            assert 2.02 < a[1] + t * (b[1] - a[1]) < 2.17


def test_narrow_gaps_match_brute_force():
    """Every gap narrower than the limit along an axis, between a box and the boundary or two
    boxes whose cross-sections overlap, and only those; the narrowest kept when capped."""
    from planners.geometry.lattice import narrow_gaps

    rng = np.random.default_rng(0)
    bound = np.array([0, 0, 0, 10, 10, 10.0])
    for _ in range(30):
        n = int(rng.integers(1, 40))
        c = rng.uniform(0, 10, (n, 3))
        b = np.hstack([c, c + rng.uniform(0.1, 2, (n, 3))])
        r = rng.uniform(0.2, 2)
        got = narrow_gaps(bound, b, r, 10**6)
        capped = narrow_gaps(bound, b, r, 2)
        for a in range(3):
            others = [(a + 1) % 3, (a + 2) % 3]
            ref = []   # (width, middle)
            for i in range(n):
                for g, mid in ((b[i, a] - bound[a], (b[i, a] + bound[a]) / 2),
                               (bound[a + 3] - b[i, a + 3], (b[i, a + 3] + bound[a + 3]) / 2)):
                    if 1e-9 < g < r:
                        ref.append((g, mid))
                for j in range(n):
                    g = b[j, a] - b[i, a + 3]
                    if 1e-9 < g < r and all(min(b[i, x + 3], b[j, x + 3]) > max(b[i, x], b[j, x]) for x in others):
                        ref.append((g, b[i, a + 3] + g / 2))
            ref = [(g, mid) for g, mid in ref if bound[a] < mid < bound[a + 3]]   # boxes reach past 10 m
            assert all(bound[a] < mid < bound[a + 3] for mid in got[a])
            assert got[a] == pytest.approx(np.unique([m for _, m in ref]))
            narrowest = sorted(ref)[:2]
            assert len(capped[a]) <= 2 and set(np.round(capped[a], 9)) == set(np.round([m for _, m in narrowest], 9))


def test_lattice_norm_is_the_free_lattice_distance():
    """The heuristic on an even lattice: the length of the shortest 26-connected move sequence,
    which is what Dijkstra finds on an empty lattice, and never below the Euclidean distance."""
    from planners.astar import lattice_norm

    n = 7
    dist = {(0, 0, 0): 0.0}
    heap = [(0.0, (0, 0, 0))]
    moves = [d for d in itertools.product((-1, 0, 1), repeat=3) if d != (0, 0, 0)]
    while heap:
        d, p = heapq.heappop(heap)
        if d > dist[p]:
            continue
        for m in moves:
            q = tuple(a + b for a, b in zip(p, m))
            if max(map(abs, q)) > n:
                continue
            nd = d + math.sqrt(sum(c * c for c in m))
            if nd < dist.get(q, math.inf) - 1e-12:
                dist[q] = nd
                heapq.heappush(heap, (nd, q))
    for q, d in dist.items():
        r = 0.1
        assert lattice_norm(q[0] * r, q[1] * r, q[2] * r) == pytest.approx(d * r, rel=1e-12, abs=1e-12)
        assert lattice_norm(q[0] * r, q[1] * r, q[2] * r) >= math.hypot(*q) * r - 1e-12


@pytest.mark.parametrize("seed", range(3))
def test_a_segment_in_clean_cells_is_free_and_the_sums_count_the_dirty_ones(seed):
    """The any-angle search skips the exact test of a segment whose cells no box touches
    (``_clean_between``): every segment so skipped is free by the reference test, the prefix sums
    count each box of cells exactly, and segments in a lattice plane beside a box are not skipped."""
    from maps.generate import HELD_OUT
    from planners.astar import _clean_between, _dirty_sums
    from planners.geometry.lattice import gap_lattice
    from reference import reference_free

    rng = np.random.default_rng(seed)
    m, *_ = HELD_OUT["pillars"](rng)
    checker = BoxChecker(m, 0.01)
    lat, _planes = gap_lattice(checker.boundary, checker.boxes, 0.4)
    nx, ny, nz = lat.shape
    dirty = lat.dirty.reshape(lat.shape)
    sums = _dirty_sums(lat.dirty, lat.shape)
    free_idx = np.flatnonzero(lat.blocked == 0)
    skipped = 0
    for _ in range(3000):
        p, u = (int(v) for v in rng.choice(free_idx, 2))
        pi, pj, pk = p // (ny * nz), (p // nz) % ny, p % nz
        ui, uj, uk = u // (ny * nz), (u // nz) % ny, u % nz
        if rng.random() < 0.5:   # in a lattice plane: the degenerate case
            ui = pi
        lo = np.minimum([pi, pj, pk], [ui, uj, uk])
        hi = np.maximum(np.maximum([pi, pj, pk], [ui, uj, uk]), lo + 1)
        count = int(dirty[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]].sum())
        clean = _clean_between(sums, ny, nz, pi, pj, pk, ui, uj, uk)
        assert clean == (count == 0)
        if clean:
            skipped += 1
            a = np.array([lat.axes[0][pi], lat.axes[1][pj], lat.axes[2][pk]])
            b = np.array([lat.axes[0][ui], lat.axes[1][uj], lat.axes[2][uk]])
            assert reference_free(np.asarray(m.boundary, float), m.blocks, a[None], b[None], grow=0.01).all()
    assert skipped > 50
    # a segment lying in a box's face, on a lattice plane through it: touching, so never skipped
    box = np.array([[1.0, 1.0, 0.0, 2.0, 2.0, 3.0]])
    wall = BoxChecker(maps.Map([0, 0, 0, 4, 4, 3], box, name="face"), 0.0)
    lat = build_lattice(wall.boundary, wall.boxes, 1.0)
    xs, ys, zs = lat.axes
    i, j0, j1, k0, k1 = (int(np.searchsorted(ax, v))
                         for ax, v in ((xs, 2.0), (ys, 1.0), (ys, 2.0), (zs, 1.0), (zs, 2.0)))
    assert (xs[i], ys[j0], ys[j1], zs[k0], zs[k1]) == (2.0, 1.0, 2.0, 1.0, 2.0)
    s = _dirty_sums(lat.dirty, lat.shape)
    assert not _clean_between(s, lat.shape[1], lat.shape[2], i, j0, k0, i, j1, k1)   # on the face x = 2
    assert _clean_between(s, lat.shape[1], lat.shape[2], i + 1, j0, k0, i + 1, j1, k1)   # 1 m off it: clean


def test_the_alternatives_run_on_a_small_first_lattice_and_can_be_turned_off():
    """The room's first lattice is small, so the shifted and the edge lattices are searched too;
    ``alternative_points`` 0 (``--alternative-points 0``) searches the first lattice alone, and
    ``edge_points`` 0 leaves out the edge lattice only: fewer expansions, here the same length."""
    from maps.bundled import load_bundled, scenario

    problem = Problem(load_bundled("room"), *scenario("room"))
    runs = {}
    for kw in ({}, {"alternative_points": 0}, {"edge_points": 0}):
        res = AStar(AStarParams(**kw)).solve(problem)
        assert res.ok
        runs[tuple(kw)] = res
    default, alone, no_edge = runs[()], runs[("alternative_points",)], runs[("edge_points",)]
    assert default.stats.extra["alternative_expansions"] > 0 and default.stats.extra["edge_expansions"] > 0
    assert "alternative_expansions" not in alone.stats.extra and "edge_expansions" not in alone.stats.extra
    assert no_edge.stats.extra["alternative_expansions"] > 0 and "edge_expansions" not in no_edge.stats.extra
    assert alone.stats.expansions < no_edge.stats.expansions < default.stats.expansions
    assert alone.length == pytest.approx(default.length, abs=1e-9)


@pytest.mark.parametrize("kind", ["thin_walls", "pillars"])
def test_the_prefix_sums_change_the_tests_run_not_the_route(kind, monkeypatch):
    """With few boxes the any-angle search tests every segment exactly instead of summing the
    dirty cells first (``PREFIX_SUM_BOXES``): the same route either way, fewer exact tests with the sums."""
    import planners.astar as astar
    from maps.generate import HELD_OUT

    m, a, b = HELD_OUT[kind](np.random.default_rng(0))
    routes, checks = [], []
    for threshold in (0, 10**9):   # always sum, never sum
        monkeypatch.setattr(astar, "PREFIX_SUM_BOXES", threshold)
        res = AStar(AStarParams(smoothing=SmoothingParams(enabled=False))).solve(Problem(m, a, b))
        assert res.ok
        routes.append(res.path)
        checks.append(res.stats.collision_checks)
    assert np.array_equal(routes[0], routes[1])
    assert checks[0] < checks[1]


def test_the_edge_lattice_has_a_plane_beside_every_face_and_refuses_too_many_points():
    from planners.geometry.lattice import EDGE_MARGIN_M, edge_lattice

    boxes = np.array([[1.0, 1.0, 0.0, 1.3, 1.2, 2.0], [2.5, 0.5, 0.5, 2.6, 3.0, 1.5]])
    boundary = np.array([0.0, 0, 0, 4, 4, 3])
    lat = edge_lattice(boundary, boxes, 0.8, 100_000)
    for a in range(3):
        for f in np.concatenate([boxes[:, a] - EDGE_MARGIN_M, boxes[:, a + 3] + EDGE_MARGIN_M]):
            if boundary[a] < f < boundary[a + 3]:
                assert np.isclose(lat.axes[a], f, rtol=0, atol=1e-12).any(), (a, f)
    # the points just beside the first box's +x face are free
    xs, ys, zs = lat.axes
    i = int(np.argmin(abs(xs - (1.3 + EDGE_MARGIN_M))))
    j, k = int(np.argmin(abs(ys - 1.2 - EDGE_MARGIN_M))), int(np.argmin(abs(zs - 2.0 - EDGE_MARGIN_M)))
    jin, kin = int(np.argmin(abs(ys - (1.0 - EDGE_MARGIN_M)))), int(np.argmin(abs(zs - 1.0)))
    blocked = lat.blocked.reshape(lat.shape)
    assert not blocked[i, j, k] and not blocked[i, jin, kin]
    # and the cell between the planes round the box's +x face is marked for the exact test
    dirty = lat.dirty.reshape(lat.shape)
    assert dirty[i - 1, jin, kin]
    assert edge_lattice(boundary, boxes, 0.8, 10) is None
