"""Other people's planners, given the same problem and the same exact segment check.

Optional: OMPL (``ompl`` on PyPI) and scikit-image; ``available()`` says which import. Each
peer returns a ``planners.problem.Result`` like ours, so the benchmark treats all alike.
"""
from __future__ import annotations

import logging
import time

import numpy as np

from planners.astar import build_lattice
from planners.problem import Problem, Result, Status

log = logging.getLogger(__name__)


def available() -> dict[str, bool]:
    out = {}
    for name, module in (("ompl", "ompl"), ("skimage", "skimage.graph")):
        try:
            __import__(module)
            out[name] = True
        except Exception:
            out[name] = False
    return out


def _ompl_problem(problem: Problem, checker):
    from ompl import base as ob
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_WARN if hasattr(ou, "LogLevel") else ou.LOG_WARN)
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for i in range(3):
        bounds.setLow(i, float(checker.boundary[i]))
        bounds.setHigh(i, float(checker.boundary[i + 3]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: checker.point_free((s[0], s[1], s[2])))

    class ExactMotionValidator(ob.MotionValidator):
        """Our exact segment test as OMPL's motion validator (no discretisation)."""

        def checkMotion(self, s1, s2, *last_valid):
            return checker.segment_free((s1[0], s1[1], s1[2]), (s2[0], s2[1], s2[2]))

    validator = ExactMotionValidator(si)
    si.setMotionValidator(validator)
    si.setup()
    pdef = ob.ProblemDefinition(si)
    start, goal = space.allocState(), space.allocState()
    for i in range(3):
        start[i] = float(problem.start[i])
        goal[i] = float(problem.goal[i])
    pdef.setStartAndGoalStates(start, goal)
    return ob, si, pdef, (space, validator, start, goal)


def _ompl_path(pdef) -> np.ndarray:
    path = pdef.getSolutionPath()
    return np.array([[path.getState(i)[j] for j in range(3)] for i in range(path.getStateCount())])


_OMPL_SEEDED = []


def _seed_ompl_once(seed: int) -> None:
    """OMPL's RNG is process-global and can be seeded only before its first use."""
    from ompl import util as ou

    if not _OMPL_SEEDED:
        ou.RNG.setSeed(int(seed) + 1)  # 0 is not accepted
        _OMPL_SEEDED.append(seed)


def ompl_solve(problem: Problem, checker, seed: int, planner: str = "RRTConnect",
               time_budget_s: float | None = None, simplify: bool = False) -> Result:
    """OMPL's ``planner`` (RRTConnect or BITstar) on ``problem``; BIT* runs its whole budget."""
    from ompl import geometric as og
    from ompl import util as ou

    _seed_ompl_once(seed)
    ob, si, pdef, keep = _ompl_problem(problem, checker)
    if planner == "BITstar":
        pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    algo = getattr(og, planner)(si)
    algo.setProblemDefinition(pdef)
    algo.setup()
    budget = time_budget_s if time_budget_s is not None else problem.time_limit_s
    checks0 = checker.checks
    t0 = time.perf_counter()
    status = algo.solve(float(budget))
    elapsed = time.perf_counter() - t0
    exact = pdef.hasExactSolution()
    stats = {"collision_checks": checker.checks - checks0, "expansions": 0, "nodes": 0}
    if not exact:
        return Result(Status.TIMEOUT, plan_time_s=elapsed, stats=stats)
    if simplify:
        og.PathSimplifier(si).simplifyMax(pdef.getSolutionPath())
        elapsed = time.perf_counter() - t0
    path = _ompl_path(pdef)
    path[0], path[-1] = problem.start, problem.goal
    del status, keep
    return Result(Status.SOLVED, path, plan_time_s=elapsed, stats=stats)


def skimage_mcp(problem: Problem, checker, resolution_m: float) -> Result:
    """scikit-image's MCP_Geometric (26-connected Dijkstra) on our lattice's voxel grid.

    Only the search is timed (the grid is built as for our A*). MCP tests cells, not edges, so
    its path may clip box corners; the benchmark's verification shows when it does.
    """
    from skimage.graph import MCP_Geometric

    lat = build_lattice(checker.boundary, checker.boxes, resolution_m)
    blocked = lat.blocked.reshape(lat.shape)[1:-1, 1:-1, 1:-1]
    costs = np.where(blocked, np.inf, 1.0)
    inner = [ax[1:-1] for ax in lat.axes]

    def nearest_free(p):
        idx = [int(np.argmin(np.abs(ax - c))) for ax, c in zip(inner, p)]
        return tuple(idx)

    s_idx, g_idx = nearest_free(problem.start), nearest_free(problem.goal)
    t0 = time.perf_counter()
    mcp = MCP_Geometric(costs, fully_connected=True)
    cum, _ = mcp.find_costs([s_idx], [g_idx])
    elapsed = time.perf_counter() - t0
    stats = {"expansions": 0, "nodes": int((~blocked).sum()), "collision_checks": 0}
    if not np.isfinite(cum[g_idx]) or blocked[s_idx] or blocked[g_idx]:
        return Result(Status.NO_PATH, plan_time_s=elapsed, stats=stats)
    cells = np.array(mcp.traceback(g_idx))
    pts = np.stack([inner[a][cells[:, a]] for a in range(3)], axis=1)
    path = np.vstack([problem.start, pts, problem.goal])
    return Result(Status.SOLVED, path, plan_time_s=elapsed, stats=stats)
