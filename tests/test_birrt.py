import numpy as np
import pytest

import maps
from planners import collision
from planners.birrt import BiRRT, BiRRTParams
from planners.collision import BoxChecker
from planners.problem import Problem, Status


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


def test_injected_checker_is_the_one_used():
    # The problem's own map is empty; the injected checker has a wall separating start and goal.
    # A planner that looked at the map instead of its checker would return the straight line.
    free = maps.Map(boundary=[0, 0, 0, 4, 4, 1], blocks=np.zeros((0, 6)))
    walled = maps.Map(boundary=[0, 0, 0, 4, 4, 1], blocks=[[1.9, -1, -1, 2.1, 5, 2]])
    problem = Problem(free, [0.5, 0.5, 0.5], [3, 3, 0.5], time_limit_s=0.5)
    res = BiRRT(BiRRTParams(max_iterations=20_000)).solve(problem, checker=BoxChecker(walled, 0.0),
                                                          rng=np.random.default_rng(0))
    assert res.status is Status.TIMEOUT and len(res.path) == 0
    assert res.stats["collision_checks"] > 0
