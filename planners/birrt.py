"""Bidirectional RRT (RRT-Connect), as in section III.C of the seed report.

Trees grow from the start and from the goal. Each iteration samples uniformly in the boundary
(or, with probability ``goal_bias``, the other tree's root), extends the active tree by at most
``step_m`` toward it when that segment is collision-free, then greedily connects the other tree
toward the new vertex, step by step, until it reaches it exactly (a checked final segment, so
the trees truly join) or is blocked. Then the trees swap roles.

Nearest neighbours: a ``scipy.spatial.cKDTree`` over most of a tree, rebuilt in batches, plus a
linear scan of the vertices added since the last rebuild.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from planners.problem import Deadline, Problem, Result, Status
from planners.smoothing import SmoothingParams

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BiRRTParams:
    """``step_m``: longest extension (metres); ``goal_bias``: probability of sampling the other
    root; ``max_iterations``: extensions before giving up with ``timeout``;
    ``rebuild_every``: vertices buffered before the k-d tree is rebuilt."""

    step_m: float = 1.5
    goal_bias: float = 0.05
    max_iterations: int = 200_000
    rebuild_every: int = 256
    smoothing: SmoothingParams = field(default_factory=SmoothingParams)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.step_m) and self.step_m > 0):
            raise ValueError(f"step must be > 0 m, got {self.step_m}")
        if not (0 <= self.goal_bias <= 1):
            raise ValueError(f"goal bias must be in [0, 1], got {self.goal_bias}")
        if self.max_iterations < 1:
            raise ValueError(f"max iterations must be >= 1, got {self.max_iterations}")


class _Tree:
    def __init__(self, root: np.ndarray, rebuild_every: int):
        self.points = np.empty((1024, 3))
        self.parent = np.empty(1024, dtype=np.int64)
        self.points[0] = root
        self.parent[0] = -1
        self.n = 1
        self.rebuild_every = rebuild_every
        self.kd = None
        self.kd_n = 0

    @property
    def root(self) -> np.ndarray:
        return self.points[0]

    def add(self, p: np.ndarray, parent: int) -> int:
        if self.n == len(self.points):
            self.points = np.resize(self.points, (2 * self.n, 3))
            self.parent = np.resize(self.parent, 2 * self.n)
        self.points[self.n] = p
        self.parent[self.n] = parent
        self.n += 1
        if self.n - self.kd_n >= self.rebuild_every:
            self.kd = cKDTree(self.points[:self.n])
            self.kd_n = self.n
        return self.n - 1

    def nearest(self, q: np.ndarray) -> int:
        best, best_d = -1, math.inf
        if self.kd is not None:
            best_d, best = self.kd.query(q)
            best_d = best_d * best_d
        tail = self.points[self.kd_n:self.n]
        if len(tail):
            d = ((tail - q) ** 2).sum(axis=1)
            i = int(np.argmin(d))
            if d[i] < best_d:
                best, best_d = self.kd_n + i, d[i]
        return int(best)

    def branch(self, i: int) -> np.ndarray:
        out = []
        while i >= 0:
            out.append(self.points[i])
            i = int(self.parent[i])
        return np.array(out)


class BiRRT:
    """RRT-Connect planner; ``solve(problem, rng=...)`` returns a ``Result``."""

    name = "birrt"

    def __init__(self, params: BiRRTParams = BiRRTParams()):
        self.params = params

    def describe(self) -> dict:
        return {"step": self.params.step_m, "goal_bias": self.params.goal_bias}

    def preflight(self, problem: Problem) -> None:
        """Nothing to refuse up front: memory grows with the trees, bounded by max_iterations."""

    def solve(self, problem: Problem, checker=None, rng: np.random.Generator | None = None) -> Result:
        from planners.pipeline import finish

        checker = checker if checker is not None else problem.checker()
        rng = rng if rng is not None else np.random.default_rng()
        deadline = Deadline(problem.time_limit_s)
        raw = self.search(problem, checker, rng, deadline)
        return finish(problem, checker, raw, deadline, self.params.smoothing)

    def search(self, problem: Problem, checker, rng: np.random.Generator, deadline: Deadline) -> Result:
        p = self.params
        lo, hi = checker.boundary[:3], checker.boundary[3:]
        trees = [_Tree(problem.start, p.rebuild_every), _Tree(problem.goal, p.rebuild_every)]
        stats = {"expansions": 0, "nodes": 2, "collision_checks": 0, "iterations": 0}
        checks0 = checker.checks
        if checker.segment_free(problem.start, problem.goal):
            stats["collision_checks"] = 1
            return Result(Status.SOLVED, np.array([problem.start, problem.goal]), stats=stats)
        a, b = 0, 1
        status = Status.TIMEOUT
        path = None
        for it in range(p.max_iterations):
            if it % 64 == 0 and deadline.expired():
                break
            ta, tb = trees[a], trees[b]
            q_rand = tb.root if rng.random() < p.goal_bias else rng.uniform(lo, hi)
            new = self._extend(ta, q_rand, checker)
            stats["expansions"] += 1
            if new >= 0:
                joined = self._connect(tb, ta.points[new], checker)
                if joined >= 0:
                    first = ta.branch(new)[::-1]
                    second = tb.branch(joined)
                    path = np.vstack([first, second[1:]])  # both end at the same point
                    if a == 1:
                        path = path[::-1]
                    status = Status.SOLVED
                    stats["iterations"] = it + 1
                    break
            a, b = b, a
        else:
            stats["iterations"] = p.max_iterations
        stats["nodes"] = trees[0].n + trees[1].n
        stats["collision_checks"] = checker.checks - checks0
        if status is not Status.SOLVED:
            return Result(status, stats=stats)
        path[0], path[-1] = problem.start, problem.goal
        return Result(Status.SOLVED, path, stats=stats)

    def _steer(self, q_near: np.ndarray, q: np.ndarray) -> np.ndarray:
        d = q - q_near
        dist = math.sqrt(float(d @ d))
        if dist <= self.params.step_m:
            return q.copy()
        return q_near + d * (self.params.step_m / dist)

    def _extend(self, tree: _Tree, q: np.ndarray, checker) -> int:
        near = tree.nearest(q)
        q_near = tree.points[near]
        q_new = self._steer(q_near, q)
        if (q_new == q_near).all() or not checker.segment_free(q_near, q_new):
            return -1
        return tree.add(q_new, near)

    def _connect(self, tree: _Tree, target: np.ndarray, checker) -> int:
        """Grow ``tree`` toward ``target`` until it is reached (index returned) or blocked (-1)."""
        cur = tree.nearest(target)
        while True:
            q_cur = tree.points[cur]
            if (q_cur == target).all():
                return cur
            q_new = self._steer(q_cur, target)
            if not checker.segment_free(q_cur, q_new):
                return -1
            cur = tree.add(q_new, cur)
