import numpy as np
import pytest

import maps
from planners import collision
from planners.birrt import BiRRT, BiRRTParams
from planners.collision import BoxChecker, segments_free
from planners.problem import Problem, Status


@pytest.mark.slow
@pytest.mark.parametrize("name", maps.names())
def test_success_rate_and_validity(name):
    m = maps.load_map(name)
    s, g = maps.scenario(name)
    # raw search only (smoothing is exercised elsewhere): the statistical test of OMPL's style
    params = BiRRTParams(smoothing=BiRRTParams().smoothing.__class__(enabled=False))
    solved = 0
    for seed in range(20):
        res = BiRRT(params).solve(Problem(m, s, g, time_limit_s=20), rng=np.random.default_rng(seed))
        if res.ok:
            solved += 1
            assert np.array_equal(res.path[0], s) and np.array_equal(res.path[-1], g)
            assert np.all(collision.segments_free(m, res.path[:-1], res.path[1:]))
    assert solved >= 19


def test_same_seed_same_path():
    m = maps.load_map("room")
    s, g = maps.scenario("room")
    a = BiRRT().solve(Problem(m, s, g), rng=np.random.default_rng(3))
    b = BiRRT().solve(Problem(m, s, g), rng=np.random.default_rng(3))
    assert a.ok and np.array_equal(a.path, b.path)


def test_global_rng_untouched():
    state = np.random.get_state()[1].copy()
    m = maps.load_map("single_cube")
    s, g = maps.scenario("single_cube")
    BiRRT().solve(Problem(m, s, g), rng=np.random.default_rng(0))
    assert np.array_equal(np.random.get_state()[1], state)


def test_enclosed_goal_times_out_within_limit():
    cage = [[2, 2, 0, 3, 2.1, 1], [2, 2.9, 0, 3, 3, 1], [2, 2, 0, 2.1, 3, 1], [2.9, 2, 0, 3, 3, 1],
            [2, 2, 0.9, 3, 3, 1], [2, 2, 0, 3, 3, 0.1]]
    m = maps.Map(boundary=[0, 0, 0, 4, 4, 1], blocks=cage)
    res = BiRRT().solve(Problem(m, [0.5, 0.5, 0.5], [2.5, 2.5, 0.5], time_limit_s=1.0),
                        rng=np.random.default_rng(0))
    assert res.status is Status.TIMEOUT
    assert res.plan_time_s < 1.1
    assert res.stats.extra["message"].startswith("the trees did not connect within the 1 s time limit")


def test_injected_checker_is_the_one_used():
    # The problem's own map is empty; the injected checker has a wall separating start and goal.
    # A planner that looked at the map instead of its checker would return the straight line.
    free = maps.Map(boundary=[0, 0, 0, 4, 4, 1], blocks=np.zeros((0, 6)))
    walled = maps.Map(boundary=[0, 0, 0, 4, 4, 1], blocks=[[1.9, -1, -1, 2.1, 5, 2]])
    problem = Problem(free, [0.5, 0.5, 0.5], [3, 3, 0.5], time_limit_s=0.5)
    res = BiRRT(BiRRTParams(max_iterations=20_000)).solve(problem, checker=BoxChecker(walled, 0.0),
                                                          rng=np.random.default_rng(0))
    assert res.status is Status.TIMEOUT and len(res.path) == 0
    assert res.stats.collision_checks > 0
    assert "within the budget of 20000 iterations" in res.stats.extra["message"]


@pytest.mark.parametrize("seed", range(5))
def test_roadmap_route_is_the_shortest_route_in_its_roadmap(seed):
    # The compiled re-route (k-nearest links checked lazily, A*) against the same roadmap built
    # in full with scipy and searched with Dijkstra: the route lengths must agree.
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra
    from scipy.spatial import cKDTree

    from planners.birrt import MAX_HASH_CELLS, _roadmap_route

    rng = np.random.default_rng(seed)
    world = maps.Map(boundary=[0, 0, 0, 10, 10, 4],
                     blocks=[[2, 0, 0, 2.5, 8, 4], [5, 2, 0, 5.5, 10, 4], [7.5, 0, 0, 8, 8, 4]], name="walls")
    checker = BoxChecker(world, 0.0)
    pts = rng.uniform([0, 0, 0], [10, 10, 4], size=(900, 3))
    pts = pts[collision.points_free(world, pts)]
    n = len(pts)
    # a random "tree": every vertex's parent is a free earlier neighbour, or none (a root)
    par = np.full(n, -1)
    for v in range(1, n):
        for u in np.argsort(np.linalg.norm(pts[:v] - pts[v], axis=1))[:3]:
            if checker.segment_free(pts[u], pts[v]):
                par[v] = u
                break
    start, goal = 0, n - 1
    k, radius = 8, 2.0
    # shells without bound: the exact k nearest (the planner's default search is approximate)
    no_joins = np.zeros(0, dtype=np.int64)
    route, _checks = _roadmap_route(pts, par, start, goal, no_joins, no_joins, checker.boundary, checker.tree,
                                    radius, k, 1 << 30, MAX_HASH_CELLS)

    dist, idx = cKDTree(pts).query(pts, k=k + 1, distance_upper_bound=radius)
    rows = np.repeat(np.arange(n), k + 1)
    cols = idx.reshape(-1)
    keep = (cols < n) & (cols != rows)
    links = np.stack([rows[keep], cols[keep]], axis=1)
    links = links[checker.segments_free(pts[links[:, 0]], pts[links[:, 1]])]
    child = np.flatnonzero(par >= 0)
    tree = np.stack([child, par[child]], axis=1)
    edges = np.unique(np.vstack([links, tree, tree[:, ::-1]]), axis=0)  # coo_matrix sums duplicates
    w = np.linalg.norm(pts[edges[:, 0]] - pts[edges[:, 1]], axis=1)
    graph = coo_matrix((w, (edges[:, 0], edges[:, 1])), shape=(n, n)).tocsr()
    ref = dijkstra(graph, directed=True, indices=start)[goal]
    if not np.isfinite(ref):
        assert len(route) == 0
        return
    assert route[0] == start and route[-1] == goal
    length = np.linalg.norm(np.diff(pts[route], axis=0), axis=1).sum()
    assert length == pytest.approx(ref, rel=1e-9)
    assert np.all(checker.segments_free(pts[route[:-1]], pts[route[1:]]))


def test_reroute_skipped_when_it_would_not_fit_in_the_limit(monkeypatch):
    # The re-route is one compiled call, so the planner starts it only when its bound on the
    # cost fits in the time left. With a bound no limit can cover, the trees' own (smoothed)
    # path must come back, valid; with the real bound the default limit always allows it.
    import planners.birrt as birrt_module

    m = maps.load_map("room")
    s, g = maps.scenario("room")
    res = BiRRT().solve(Problem(m, s, g), rng=np.random.default_rng(0))
    assert res.ok and res.stats.extra["rerouted"] is True
    monkeypatch.setattr(birrt_module, "ROUTE_SECONDS_PER_VERTEX", 1e9)
    res = BiRRT().solve(Problem(m, s, g), rng=np.random.default_rng(0))
    assert res.ok and res.stats.extra["rerouted"] is False
    assert np.all(collision.segments_free(m, res.path[:-1], res.path[1:]))


@pytest.mark.parametrize("name", ["room", "maze"])
def test_no_seed_goes_the_long_way(name):
    """Seeds 0-39 (room) / 0-19 (maze): the single search without the lattice route goes round
    the long way on several seeds; with it (the default) none does, every path is valid, one
    re-route suffices and a seed gives the same path again."""
    from planners.registry import make_planner

    m = maps.load_map(name)
    problem = Problem(m, *maps.scenario(name))
    best = {"room": 10.485, "maze": 70.156}[name]   # the shortest lengths known for the scenarios
    long_way = {"birrt": 0, "birrt_one": 0}
    for seed in range(40 if name == "room" else 20):
        for planner in long_way:
            r = make_planner(planner).solve(problem, rng=np.random.default_rng(seed))
            assert r.ok and np.all(segments_free(m, r.path[:-1], r.path[1:]))
            long_way[planner] += r.length > 1.1 * best
            if planner == "birrt" and seed < 5:
                assert r.stats.extra["searches"] == 1 and r.stats.extra["lead_length"] > 0
                again = make_planner(planner).solve(problem, rng=np.random.default_rng(seed))
                assert np.array_equal(r.path, again.path)
    assert long_way["birrt_one"] >= 2 and long_way["birrt"] == 0


def test_lead_route_is_free_and_joins_start_and_goal():
    from planners.birrt import _Chain, _union
    from planners.problem import Deadline, Stats

    m = maps.load_map("maze")
    problem = Problem(m, *maps.scenario("maze"))
    checker = problem.checker()
    stats = Stats()
    chain = BiRRT()._lead(problem, checker, 30_000, Deadline(10), stats)
    assert isinstance(chain, _Chain)
    path = chain.P[0, : chain.N[0]]
    assert np.array_equal(path[0], problem.start) and np.array_equal(path[-1], problem.goal)
    assert np.all(checker.segments_free(path[:-1], path[1:]))
    assert stats.extra["lead_length"] == pytest.approx(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    # 30,000 iterations ask for 30,000 lattice points: more than the minimum and 64 a box
    volume = np.prod(np.subtract(m.boundary[3:6], m.boundary[:3]))
    assert stats.extra["lead_resolution_m"] == pytest.approx((volume / 30_000) ** (1 / 3))
    # as a pair of joined trees: tree 0 is the path from the start, tree 1 the goal alone
    pts, par, ja, jb, goal = _union([chain])
    assert goal == chain.N[0] and np.array_equal(pts[goal], problem.goal)
    assert np.all(par[1 : chain.N[0]] == np.arange(chain.N[0] - 1)) and par[0] == -1 and par[goal] == -1
    assert np.array_equal(pts[ja], pts[jb])


HOLE_WALL = [[4.9, 0, 0, 5.1, 10, 5.2], [4.9, 0, 5.6, 5.1, 10, 10], [4.9, 0, 5.2, 5.1, 5.2, 5.6],
             [4.9, 5.6, 5.2, 5.1, 10, 5.6]]   # a wall at x = 5 with a 0.4 m hole round (5, 5.4, 5.4)


def test_lead_lattice_gets_a_plane_through_an_opening_narrower_than_its_spacing():
    """No point of the even 0.99 m lattice (1,024 points) lies in the hole, but the planes
    through the middle of every narrower gap put one there: the lattice route goes through it."""
    from planners.geometry.lattice import narrow_gaps

    m = maps.Map(boundary=[0, 0, 0, 10, 10, 10], blocks=HOLE_WALL, name="hole")
    problem = Problem(m, [2, 2, 2], [8, 8, 8], time_limit_s=20)
    gaps = narrow_gaps(np.asarray(m.boundary, float), problem.checker().boxes, 0.99)
    assert len(gaps[0]) == 0 and gaps[1] == pytest.approx([5.4]) and gaps[2] == pytest.approx([5.4])
    r = BiRRT(BiRRTParams(lead_cells_per_iteration=0.0)).solve(problem, rng=np.random.default_rng(0))
    assert r.ok and np.all(segments_free(m, r.path[:-1], r.path[1:]))
    assert r.stats.extra["searches"] == 1 and r.stats.extra["lead_length"] < 11.0   # through the hole
    assert r.length < 10.5   # the wall spans the boundary, so the hole is the only way; straight: 10.39 m


def test_without_a_lattice_route_independent_searches_run(monkeypatch):
    """The same hole with the gap planes off: the even lattice finds nothing, so the second
    opinions come from independent searches."""
    import planners.geometry.lattice as lattice_module

    monkeypatch.setattr(lattice_module, "narrow_gaps", lambda *args, **kw: [np.zeros(0)] * 3)
    m = maps.Map(boundary=[0, 0, 0, 10, 10, 10], blocks=HOLE_WALL, name="hole")
    problem = Problem(m, [2, 2, 2], [8, 8, 8], time_limit_s=20)
    r = BiRRT(BiRRTParams(lead_cells_per_iteration=0.0)).solve(problem, rng=np.random.default_rng(0))
    assert r.ok and np.all(segments_free(m, r.path[:-1], r.path[1:]))
    assert "lead_length" not in r.stats.extra and r.stats.extra["searches"] >= 2
    assert r.stats.extra["lead_resolution_m"] == pytest.approx((1000 / BiRRTParams().lead_cells) ** (1 / 3))


def test_lead_spacing_shares_the_points_among_the_long_axes():
    from planners.birrt import lead_spacing

    assert lead_spacing([30, 30, 6], 2048) == pytest.approx((30 * 30 * 6 / 2048) ** (1 / 3))
    # a 10 m tall, 1.4 km wide forest: one layer in height, the points spread over the ground
    r = lead_spacing([1400, 1400, 10], 2048)
    assert r == pytest.approx(1400 / 2048 ** 0.5)
    # however thin, never far more points than asked for
    for extent in ([100, 0.1, 0.1], [1e-9, 1e-9, 1e-9], [5, 5, 1e6]):
        r = lead_spacing(extent, 2048)
        assert np.prod(np.floor(np.asarray(extent) / r) + 1) <= 4 * 2048
