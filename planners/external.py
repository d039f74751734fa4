"""Someone else's planner, written to the course's interface, run in a child process.

``ExternalPlanner`` hands the map and the query to ``planners.foreign.run_child`` (which runs
the user's code under limits that hold for everything it starts) and judges the path it returns
exactly, as it is: no smoothing of ours. Whatever the child answers is untrusted input; a
malformed answer is the planner's ``error``.
"""
from __future__ import annotations

import contextlib
import dataclasses
import os
import tempfile
from dataclasses import dataclass

import numpy as np

from maps.format import DEFAULT_COLOR
from planners.foreign import DEFAULT_MEMORY_LIMIT_BYTES, SpecError, check_spec, effective_memory_limit, run_child
from planners.geometry.exact import judge_path
from maps.pathfile import MAX_PATH_POINTS, too_many_points
from planners.params import cli
from planners.problem import Problem, Result, Stats, Status


def course_arrays(world_map) -> tuple[np.ndarray, np.ndarray]:
    """The course's ``boundary`` (1, 9) and ``blocks`` (N, 9): xmin ymin zmin xmax ymax zmax r g b."""
    boundary = np.concatenate([np.asarray(world_map.boundary, dtype=np.float64), DEFAULT_COLOR])[None, :]
    blocks = np.hstack([np.asarray(world_map.blocks, dtype=np.float64).reshape(-1, 6),
                        np.asarray(world_map.colors, dtype=np.float64).reshape(-1, 3)])
    return boundary, blocks


@dataclass(frozen=True)
class ExternalParams:
    """A planner written to the course's interface, run in a child process.

    ``spec``: FILE.py:NAME or package.module:NAME; ``memory_limit_bytes``: what the child and
    every process it starts may hold together (and each its address space); ``seed``: NumPy's (and ``random``'s) global seed in the child; ``log_path``: where its
    output goes (None: a temporary file, removed). The time limit is the problem's. Its path is
    taken as it is (no smoothing) and judged exactly (``planners.geometry.exact``)."""

    spec: str
    memory_limit_bytes: int = cli(DEFAULT_MEMORY_LIMIT_BYTES, "memory-limit",
                                  "memory limit of a FILE.py:NAME planner and everything it starts, bytes (K, M, G "
                                  "suffixes; default 4G)", kind="bytes")
    seed: int = 0
    log_path: str | None = None
    goal_tolerance_m: float = 1e-6


class ExternalPlanner:
    """``solve(problem)`` runs the user's planner in a child and judges its path exactly.

    Statuses: ``solved`` (the path passed every exact check), ``invalid`` (it did not: the
    result keeps the path and ``stats.extra["judgement"]``), ``no_path`` (it returned None or
    nothing), ``timeout``, ``error``, ``memory``. ``plan_time_s`` is its ``plan()`` call alone."""

    name = "external"

    def __init__(self, params: ExternalParams):
        self.params = params
        self.name = params.spec

    def describe(self) -> dict:
        return {"memory_limit_bytes": effective_memory_limit(self.params.memory_limit_bytes)[0]}

    def preflight(self, problem: Problem) -> None:
        """The spec names a file and an object with the course's interface (a child imports it
        and looks, calling nothing); raises SpecError. A module that fails on import is left to
        ``solve``, where it is the planner's ``error``."""
        check_spec(self.params.spec)
        effective_memory_limit(self.params.memory_limit_bytes)   # a ulimit -v too small for any child
        with tempfile.TemporaryDirectory(prefix="boxplan-probe-") as tmp:
            empty = np.zeros((0, 9))
            request = {"mode": np.asarray("probe"), "boundary": np.zeros((1, 9)), "blocks": empty,
                       "start": np.zeros(3), "goal": np.zeros(3), "seed": np.asarray(0),
                       "max_points": np.asarray(MAX_PATH_POINTS)}
            out = run_child(self.params.spec, request, 10.0, self.params.memory_limit_bytes,
                            os.path.join(tmp, "probe.log"))
        if out.status == "interface":
            raise SpecError(out.message)

    def solve(self, problem: Problem, checker=None, rng=None) -> Result:
        boundary, blocks = course_arrays(problem.map)
        request = {"mode": np.asarray("planner"), "boundary": boundary, "blocks": blocks,
                   "start": np.array(problem.start, dtype=np.float64), "goal": np.array(problem.goal, dtype=np.float64),
                   "seed": np.asarray(int(self.params.seed)), "max_points": np.asarray(MAX_PATH_POINTS)}
        own_log = self.params.log_path is None
        log_path = self.params.log_path or tempfile.mkstemp(prefix="boxplan-planner-", suffix=".log")[1]
        try:
            out = run_child(self.params.spec, request, problem.time_limit_s, self.params.memory_limit_bytes, log_path)
        finally:
            if own_log:
                with contextlib.suppress(OSError):
                    os.unlink(log_path)
        if out.status == "interface":
            raise SpecError(out.message)
        extra = {"message": out.message, "child_wall_s": out.wall_s, "peak_rss_bytes": out.peak_bytes,
                 "setup_time_s": out.setup_s, "processes_left_running": out.left_running,
                 "pid_namespace": out.namespace}
        stats = Stats(extra=extra)
        if out.status != "solved":
            return Result(Status(out.status), plan_time_s=out.plan_s, stats=stats)
        path, why = _answer_path(out.arrays)
        if path is None:
            extra["message"] = why
            return Result(Status.ERROR, plan_time_s=out.plan_s, stats=stats)
        stats.raw_vertices = stats.final_vertices = len(path)
        judgement = judge_path(problem.map, path, problem.start, problem.goal, problem.clearance,
                               self.params.goal_tolerance_m)
        extra["judgement"] = judgement
        return Result(Status.SOLVED if judgement.valid else Status.INVALID, path, plan_time_s=out.plan_s,
                      stats=dataclasses.replace(stats, raw_length=judgement.length, final_length=judgement.length))


def _answer_path(arrays: dict) -> tuple[np.ndarray | None, str]:
    """(the path a "solved" answer carries, "") or (None, why it is no path)."""
    path = arrays.get("path")
    if path is None:
        return None, "its answer says solved but holds no path"
    if path.dtype != np.float64 or path.ndim != 2 or path.shape[1] != 3 or not len(path):
        return None, f"its answer's path is a {path.dtype} array of shape {path.shape}, not (K, 3) numbers"
    if (why := too_many_points(len(path))) is not None:
        return None, f"plan() returned {len(path)} points: {why}"
    if not np.all(np.isfinite(path)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(path), axis=1))[0])
        return None, f"plan() returned a path whose point {bad} is not finite: {path[bad].tolist()}"
    return path, ""
