"""Property-based tests: every planner of ours (the registry's, variants included) on random maps
returns a verified path or a named status."""
import numpy as np
from hypothesis import HealthCheck, given, settings, strategies as st

import maps
from planners import collision, registry
from planners.problem import InvalidProblem, Problem, Status

box = st.tuples(st.floats(0, 3.5), st.floats(0, 3.5), st.floats(0, 1.5),
                st.floats(0.05, 1.5), st.floats(0.05, 1.5), st.floats(0.05, 1.5))
point = st.tuples(st.floats(0, 4), st.floats(0, 4), st.floats(0, 2))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(st.lists(box, max_size=12), point, point, st.integers(0, 2**32 - 1))
def test_planners_return_verified_path_or_named_status(boxes, start, goal, seed):
    blocks = np.array([[x, y, z, x + dx, y + dy, z + dz] for x, y, z, dx, dy, dz in boxes]).reshape(-1, 6)
    m = maps.Map(boundary=[0, 0, 0, 4, 4, 2], blocks=blocks)
    try:
        problem = Problem(m, start, goal, clearance=0.01, time_limit_s=2.0)
    except InvalidProblem:
        return  # start or goal in a box: refused with a named error, as it should be
    for name in registry.ours():
        coarse = {"resolution_m": 0.2} if "resolution" in registry.entry(name).options else {}
        res = registry.make_planner(name, **coarse).solve(problem, rng=np.random.default_rng(seed))
        assert isinstance(res.status, Status)
        if res.ok:
            assert np.array_equal(res.path[0], problem.start) and np.array_equal(res.path[-1], problem.goal)
            assert np.all(collision.segments_free(m, res.path[:-1], res.path[1:]))
            assert np.all(problem.checker().segments_free(res.path[:-1], res.path[1:]))
        else:
            assert len(res.path) == 0
        assert res.plan_time_s < 2.0 * 1.1 + 0.2
