"""Other people's planners as registered planners: same Problem, same exact segment check,
same Result, same exact re-check before a path is reported.

Optional dependencies: OMPL (``ompl`` on PyPI) and scikit-image (``pip install -e '.[peers]'``);
``available()`` says which import. Each peer times itself, around its own solve call, so
the benchmark's time ratios compare searches, not our set-up around them.
"""
from __future__ import annotations

import importlib.util
import logging
import time
from dataclasses import dataclass

import numpy as np

from planners.astar import AStar, AStarParams
from planners.collision import points_free
from planners.geometry.lattice import build_lattice
from planners.params import cli
from planners.pipeline import Planner, recheck
from planners.problem import Deadline, InvalidProblem, Problem, Result, Stats, Status, check_number

log = logging.getLogger(__name__)

PEER_MODULES = {"ompl": "ompl", "skimage": "skimage.graph"}


def available() -> dict[str, bool]:
    """Which optional peer packages import here."""
    out = {}
    for name, module in PEER_MODULES.items():
        try:
            out[name] = importlib.util.find_spec(module.split(".")[0]) is not None and bool(__import__(module))
        except Exception:
            out[name] = False
    return out


class PeerPlanner(Planner):
    """A peer: ``search`` returns its raw result, timed by itself; no smoothing of ours."""

    package = ""   # the key of PEER_MODULES it needs

    def __init__(self, params):
        if not available().get(self.package):
            raise InvalidProblem(f"{type(self).__name__} needs the optional package {self.package}: pip install -e '.[peers]'")
        super().__init__(params)

    def solve(self, problem: Problem, checker=None, rng: np.random.Generator | None = None) -> Result:
        checker = checker if checker is not None else problem.checker()
        rng = rng if rng is not None else np.random.default_rng()
        raw = self.search(problem, checker, rng, Deadline(problem.time_limit_s))
        raw.stats.search_time_s = raw.plan_time_s
        raw.stats.raw_length = raw.stats.final_length = raw.length if raw.ok else 0.0
        raw.stats.raw_vertices = raw.stats.final_vertices = len(raw.path)
        return recheck(problem, checker, raw)


# ----------------------------------------------------------------------------------------
# OMPL


@dataclass(frozen=True)
class OMPLParams:
    """``algorithm``: an OMPL geometric planner (RRTConnect, BITstar); ``simplify``: run OMPL's
    path simplifier after the first solution; ``time_budget_s``: how long it may plan (None:
    the problem's time limit; BIT* plans for its whole budget)."""

    algorithm: str = "RRTConnect"
    simplify: bool = False
    time_budget_s: float | None = None

    def __post_init__(self) -> None:
        if self.algorithm not in ("RRTConnect", "BITstar"):
            raise InvalidProblem(f"OMPL algorithm must be RRTConnect or BITstar, got {self.algorithm!r}")
        if self.time_budget_s is not None:
            check_number(self.time_budget_s, "OMPL time budget", "s", above=0)


_OMPL_SEED: list[int] = []


def _seed_ompl(seed: int) -> bool:
    """Seed OMPL's process-global RNG; True when it took (it can be seeded only once, before
    its first use: the benchmark runs every OMPL job in a fresh process for that reason)."""
    from ompl import util as ou

    if _OMPL_SEED:
        if _OMPL_SEED[0] != seed:
            log.warning("OMPL's RNG was seeded with %d in this process; seed %d cannot take effect",
                        _OMPL_SEED[0], seed)
        return _OMPL_SEED[0] == seed
    ou.RNG.setSeed(int(seed))
    _OMPL_SEED.append(seed)
    return True


def _ompl_space_information(boundary, point_free, start, goal, motion_validator=None):
    """OMPL's space information over ``boundary`` (6,) with ``point_free`` as its state validity
    checker and ``motion_validator`` (a factory of ``si``; None: OMPL's own, sampling each motion),
    and a problem definition from ``start`` to ``goal``: (ob, si, pdef, objects to keep alive)."""
    from ompl import base as ob
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_WARN if hasattr(ou, "LogLevel") else ou.LOG_WARN)
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for i in range(3):
        bounds.setLow(i, float(boundary[i]))
        bounds.setHigh(i, float(boundary[i + 3]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: point_free((s[0], s[1], s[2])))
    validator = motion_validator(si) if motion_validator is not None else None
    if validator is not None:
        si.setMotionValidator(validator)
    si.setup()
    pdef = ob.ProblemDefinition(si)
    a, b = space.allocState(), space.allocState()
    for i in range(3):
        a[i] = float(start[i])
        b[i] = float(goal[i])
    pdef.setStartAndGoalStates(a, b)
    return ob, si, pdef, (space, validator, a, b)


def _ompl_problem(problem: Problem, checker):
    from ompl import base as ob

    class ExactMotionValidator(ob.MotionValidator):
        """Our exact segment test as OMPL's motion validator (no discretisation)."""

        def checkMotion(self, s1, s2, *last_valid):
            return checker.segment_free((s1[0], s1[1], s1[2]), (s2[0], s2[1], s2[2]))

    return _ompl_space_information(checker.boundary, checker.point_free, problem.start, problem.goal,
                                   ExactMotionValidator)


def ompl_as_usually_set_up(world_map, start, goal, seed: int | None = None, time_s: float = 2.0,
                           simplify: bool = False):
    """OMPL's RRTConnect the way most users set it up: a state validity checker only (the exact
    point test on the map's closed boxes), so OMPL's default DiscreteMotionValidator checks each
    motion at samples 1 % of the space's extent apart. Returns its (K, 3) path, unverified (for
    ``scripts/bench_validate.py`` and the tests: what validation catches), or None."""
    from ompl import geometric as og

    if seed is not None:
        _seed_ompl(int(seed) + 1)   # OMPL refuses seed 0
    _ob, si, pdef, keep = _ompl_space_information(world_map.boundary,
                                                  lambda p: bool(points_free(world_map, [p])[0]), start, goal)
    planner = og.RRTConnect(si)
    planner.setProblemDefinition(pdef)
    planner.setup()
    planner.solve(float(time_s))
    if not pdef.hasExactSolution():
        return None
    path = pdef.getSolutionPath()
    if simplify:
        og.PathSimplifier(si).simplifyMax(path)
    del keep
    return np.array([[path.getState(k)[i] for i in range(3)] for k in range(path.getStateCount())])


class OMPLPlanner(PeerPlanner):
    """OMPL's RRTConnect (optionally simplified) or BIT*, with our exact segment check."""

    name = "ompl_rrtconnect"
    package = "ompl"
    reported = {"algorithm": "algorithm", "simplify": "simplify", "time_budget": "time_budget_s"}

    def search(self, problem: Problem, checker, rng: np.random.Generator, deadline: Deadline) -> Result:
        from ompl import geometric as og

        p = self.params
        seeded = _seed_ompl(int(rng.integers(1, 2**31 - 1)))  # OMPL refuses seed 0
        ob, si, pdef, keep = _ompl_problem(problem, checker)
        if p.algorithm == "BITstar":
            pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
        algo = getattr(og, p.algorithm)(si)
        algo.setProblemDefinition(pdef)
        algo.setup()
        checks0 = checker.checks
        t0 = time.perf_counter()
        algo.solve(float(p.time_budget_s if p.time_budget_s is not None else problem.time_limit_s))
        elapsed = time.perf_counter() - t0
        stats = Stats(extra={"seed_honoured": seeded})
        if not pdef.hasExactSolution():
            stats.collision_checks = checker.checks - checks0
            return Result(Status.TIMEOUT, plan_time_s=elapsed, stats=stats)
        if p.simplify:
            og.PathSimplifier(si).simplifyMax(pdef.getSolutionPath())
            elapsed = time.perf_counter() - t0
        solution = pdef.getSolutionPath()
        path = np.array([[solution.getState(i)[j] for j in range(3)] for i in range(solution.getStateCount())])
        path[0], path[-1] = problem.start, problem.goal
        stats.collision_checks = checker.checks - checks0
        del keep
        return Result(Status.SOLVED, path, plan_time_s=elapsed, stats=stats)


# ----------------------------------------------------------------------------------------
# scikit-image


@dataclass(frozen=True)
class MCPParams:
    """``resolution_m``: spacing of the voxel grid MCP searches (our A* lattice's points)."""

    resolution_m: float = cli(0.1, "resolution", "spacing of the voxel grid MCP searches, m (default 0.1)")

    def __post_init__(self) -> None:
        check_number(self.resolution_m, "resolution", "m", above=0)


class SkimageMCP(PeerPlanner):
    """scikit-image's MCP_Geometric (26-connected Dijkstra) on our lattice's voxel grid.

    Only the search is timed (the grid is built as for our A*). MCP tests cells, not edges, so
    its path may clip box corners: the exact re-check then calls it ``invalid``.
    """

    name = "skimage_mcp"
    package = "skimage"
    reported = {"resolution": "resolution_m"}

    def preflight(self, problem: Problem) -> None:
        AStar(AStarParams(resolution_m=self.params.resolution_m)).preflight(problem)

    def search(self, problem: Problem, checker, rng, deadline: Deadline) -> Result:
        from skimage.graph import MCP_Geometric

        lat = build_lattice(checker.boundary, checker.boxes, self.params.resolution_m)
        blocked = lat.blocked.reshape(lat.shape)[1:-1, 1:-1, 1:-1]
        costs = np.where(blocked, np.inf, 1.0)
        inner = [ax[1:-1] for ax in lat.axes]

        def nearest(p):
            return tuple(int(np.argmin(np.abs(ax - c))) for ax, c in zip(inner, p))

        s_idx, g_idx = nearest(problem.start), nearest(problem.goal)
        t0 = time.perf_counter()
        mcp = MCP_Geometric(costs, fully_connected=True)
        cum, _ = mcp.find_costs([s_idx], [g_idx])
        elapsed = time.perf_counter() - t0
        stats = Stats(nodes=int((~blocked).sum()))
        if not np.isfinite(cum[g_idx]) or blocked[s_idx] or blocked[g_idx]:
            return Result(Status.NO_PATH, plan_time_s=elapsed, stats=stats)
        cells = np.array(mcp.traceback(g_idx))
        pts = np.stack([inner[a][cells[:, a]] for a in range(3)], axis=1)
        return Result(Status.SOLVED, np.vstack([problem.start, pts, problem.goal]), plan_time_s=elapsed, stats=stats)
