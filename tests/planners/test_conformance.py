"""One harness for every registered planner (ours, their variants, the peers whose packages are
installed), as OMPL's planner tests drive every planner through the same environments: a new
planner gets the whole suite by registering."""
import numpy as np
import pytest

import maps
from fakes import ConstantChecker
from planners import collision, registry
from planners.geometry.polyline import path_length
from planners.peers import available
from planners.problem import Problem, Stats, Status

WALL = maps.Map(boundary=[0, 0, 0, 6, 4, 3], blocks=[[2.8, 0, 0, 3.2, 3.0, 3.0]], name="wall")
# the goal inside a closed shell of six slabs: no path at any resolution
SEALED = maps.Map(boundary=[0, 0, 0, 6, 6, 6], name="sealed",
                  blocks=[[3, 3, 3, 5, 5, 3.2], [3, 3, 4.8, 5, 5, 5], [3, 3, 3, 3.2, 5, 5], [4.8, 3, 3, 5, 5, 5],
                          [3, 3, 3, 5, 3.2, 5], [3, 4.8, 3, 5, 5, 5]])


def installed(name: str) -> bool:
    e = registry.entry(name)
    return not e.peer or available().get(e.peer, False)


PLANNERS = [n for n in registry.names() if installed(n)]


def make(name: str):
    """The planner as registered; one with a fixed time budget (BIT*) gets a short one."""
    fast = {"time_budget_s": 0.5} if "time_budget_s" in registry.entry(name).overrides else {}
    return registry.make_planner(name, **fast)


def RejectsEverything(problem):
    """A checker that blocks every segment (with the problem's real boxes and tree, so that a
    planner's own kernels still run): no planner may return a path through it."""
    return ConstantChecker(problem.map.boundary, free=False, inner=problem.checker())


def assert_result_is_honest(problem: Problem, res, limit_s: float) -> None:
    assert isinstance(res.status, Status) and isinstance(res.stats, Stats)
    assert 0.0 <= res.plan_time_s <= limit_s * 1.2 + 0.5
    assert res.ok == (res.status is Status.SOLVED)
    if res.ok:
        assert np.array_equal(res.path[0], problem.start) and np.array_equal(res.path[-1], problem.goal)
        assert np.all(collision.segments_free(problem.map, res.path[:-1], res.path[1:]))
        assert np.all(problem.checker().segments_free(res.path[:-1], res.path[1:]))
        assert res.length == pytest.approx(path_length(res.path))
    else:
        assert len(res.path) == 0
    for field in ("expansions", "nodes", "collision_checks"):
        assert isinstance(getattr(res.stats, field), (int, np.integer)) and getattr(res.stats, field) >= 0


@pytest.mark.parametrize("name", PLANNERS)
def test_it_solves_a_wall_with_a_verified_path(name):
    problem = Problem(WALL, [1, 1, 1.5], [5, 1, 1.5], clearance=0.01, time_limit_s=10)
    res = make(name).solve(problem, rng=np.random.default_rng(0))
    assert_result_is_honest(problem, res, 10)
    assert res.ok, (name, res.status, res.stats.extra.get("message"))


@pytest.mark.slow
@pytest.mark.parametrize("name", PLANNERS)
def test_it_finds_nothing_in_a_sealed_world_and_says_why(name):
    problem = Problem(SEALED, [1, 1, 1], [4, 4, 4], clearance=0.01, time_limit_s=2)
    res = make(name).solve(problem, rng=np.random.default_rng(0))
    assert_result_is_honest(problem, res, 2)
    assert res.status in (Status.NO_PATH, Status.TIMEOUT, Status.INVALID) and not res.ok


@pytest.mark.parametrize("name", PLANNERS)
def test_a_checker_that_rejects_everything_gives_no_path(name):
    problem = Problem(WALL, [1, 1, 1.5], [5, 1, 1.5], clearance=0.01, time_limit_s=2)
    res = make(name).solve(problem, checker=RejectsEverything(problem), rng=np.random.default_rng(0))
    assert not res.ok and len(res.path) == 0, (name, res.status)


@pytest.mark.parametrize("name", [n for n in PLANNERS if registry.entry(n).seeded and not registry.entry(n).fresh_process])
def test_the_same_seed_gives_the_same_path(name):
    problem = Problem(maps.load_map("room"), *maps.scenario("room"), clearance=0.01, time_limit_s=10)
    a = make(name).solve(problem, rng=np.random.default_rng(7))
    b = make(name).solve(problem, rng=np.random.default_rng(7))
    assert a.ok and np.array_equal(a.path, b.path)
