"""What every planner does after its search: smoothing and the exact re-check."""
from __future__ import annotations

import dataclasses
import logging

import numpy as np

from planners.collision import segments_free
from planners.problem import Deadline, Problem, Result, Status
from planners.smoothing import QUICK_SMOOTHING, SmoothingParams, smooth_path
from planners.taut import tighten

log = logging.getLogger(__name__)


class Planner:
    """What every planner shares: ``solve(problem, checker=None, rng=...)`` = its own
    ``search``, then ``finish``; returns a ``Result``.

    Subclasses set ``name`` and ``Params`` (a dataclass with a ``smoothing`` field) and implement
    ``search(problem, checker, rng, deadline) -> Result`` returning the raw path. ``checker``
    (default: the problem's boxes inflated by its clearance) must expose ``boundary`` and
    ``boxes`` (what compiled loops read) and ``segments_free`` (what ``finish`` re-checks with).
    """

    name = "planner"
    reported: dict = {}   # report key -> parameter field, e.g. {"weight": "weight"}
    Params: type | None = None   # the parameter dataclass: its defaults when none are given

    def __init__(self, params=None):
        self.params = params if params is not None else self.Params()

    def describe(self) -> dict:
        """The parameters a report shows, under their report names."""
        return {key: getattr(self.params, attr) for key, attr in self.reported.items()}

    def preflight(self, problem: Problem) -> None:
        """Refuse, before anything is allocated, work that would not fit (default: nothing to refuse)."""

    def solve(self, problem: Problem, checker=None, rng: np.random.Generator | None = None) -> Result:
        """Plan ``problem``; ``checker`` defaults to its boxes inflated by its clearance.

        The time limit covers everything from here on, the checker's box tree included."""
        deadline = Deadline(problem.time_limit_s)
        checker = checker if checker is not None else problem.checker()
        rng = rng if rng is not None else np.random.default_rng()
        raw = self.search(problem, checker, rng, deadline)
        return finish(problem, checker, raw, deadline, self.params.smoothing)

    def search(self, problem: Problem, checker, rng: np.random.Generator, deadline: Deadline) -> Result:
        raise NotImplementedError


def finish(problem: Problem, checker, raw: Result, deadline: Deadline, smoothing: SmoothingParams) -> Result:
    """Smooth a raw result's path and re-check it exactly before anyone sees it.

    ``plan_time_s`` covers the search, the smoothing and the taut stage. Smoothing stops at the deadline and
    keeps the best valid path it has (every path it holds is valid), so a path found inside the
    limit is returned even when smoothing is cut short (``stats.smoothing_cut_short``). A
    path that fails the exact closed-box re-check on the original map is never returned: the
    result is ``invalid`` with ``stats.rejected_path`` set, logged as an error (a planner or
    checker bug).
    """
    stats = dataclasses.replace(raw.stats, extra=dict(raw.stats.extra))
    stats.search_time_s = deadline.elapsed()
    if not raw.ok:
        return Result(raw.status, plan_time_s=deadline.elapsed(), stats=stats)
    before = checker.checks
    path = _post_process(raw.path, checker, smoothing, deadline, stats)
    # another way round may tighten to a shorter path than the one the search preferred
    quick = dataclasses.replace(smoothing, max_sweeps=min(smoothing.max_sweeps, QUICK_SMOOTHING.max_sweeps),
                                steps=min(smoothing.steps, QUICK_SMOOTHING.steps),
                                max_rounds=min(smoothing.max_rounds, QUICK_SMOOTHING.max_rounds))
    for other in raw.alternatives if smoothing.enabled else ():
        if deadline.expired():
            break
        trial = dataclasses.replace(stats, extra={})
        # quick smoothing is enough before the taut stage: the shortest of the taut paths wins
        candidate = _post_process(other, checker, quick, deadline, trial)
        if trial.final_length < stats.final_length and not trial.smoothing_cut_short:
            path = candidate
            for name in _POST_FIELDS:
                setattr(stats, name, getattr(trial, name))
            stats.extra["alternative_chosen"] = True
    stats.smoothing_checks = checker.checks - before
    stats.collision_checks += stats.smoothing_checks
    return recheck(problem, checker, Result(Status.SOLVED, path, plan_time_s=deadline.elapsed(), stats=stats))


# what smoothing and the taut stage write into Stats (taken from a chosen alternative)
_POST_FIELDS = ("raw_length", "raw_vertices", "shortcut_length", "final_length", "final_vertices",
                "smoothing_rounds", "smoothing_cut_short", "taut_length_before", "taut_rounds",
                "bends_on_edges", "taut_residual")


def _post_process(path: np.ndarray, checker, smoothing: SmoothingParams, deadline: Deadline, stats) -> np.ndarray:
    path = smooth_path(path, checker, smoothing, deadline, stats)
    if smoothing.enabled and smoothing.taut:
        path = taut_path(path, checker, smoothing.taut_rounds, deadline, stats)
    return path


def taut_path(path: np.ndarray, checker, rounds: int, deadline: Deadline | None, stats) -> np.ndarray:
    """The taut stage on a free path; fills the taut fields of ``stats``; the deadline cuts it
    short between rounds (``stats.smoothing_cut_short``) with the path it holds, still free."""
    path, taut = tighten(path, checker, deadline=deadline, max_rounds=rounds)
    stats.taut_length_before = taut["length_before_m"]
    stats.taut_rounds = taut["rounds"]
    stats.bends_on_edges = taut["bends_on_edges"]
    stats.taut_residual = taut["residual"]
    stats.smoothing_cut_short = stats.smoothing_cut_short or taut["cut_short"]
    stats.final_length = taut["length_after_m"]
    stats.final_vertices = int(len(path))
    return path


def recheck(problem: Problem, checker, result: Result) -> Result:
    """The final exact re-check of a solved result, on the map's boxes and on the checker's
    (inflated) ones; a path failing either becomes ``invalid`` (logged as an error)."""
    if not result.ok:
        return result
    stats = dataclasses.replace(result.stats, extra=dict(result.stats.extra))
    path = np.array(result.path, dtype=float)
    path[0], path[-1] = problem.start, problem.goal
    ok_exact = bool(np.all(segments_free(problem.map, path[:-1], path[1:])))
    ok_planner = bool(np.all(checker.segments_free(path[:-1], path[1:])))
    if not (ok_exact and ok_planner):
        log.error("planner produced a path that fails the exact re-check (%s); rejected as invalid",
                  "the map's boxes" if not ok_exact else "the inflated boxes")
        stats.rejected_path = True
        return Result(Status.INVALID, plan_time_s=result.plan_time_s, stats=stats)
    return Result(Status.SOLVED, path, plan_time_s=result.plan_time_s, stats=stats)
