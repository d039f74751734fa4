"""Bidirectional RRT (RRT-Connect), as in section III.C of the seed report.

Trees grow from the start and from the goal. Each iteration samples uniformly in the boundary
(or, with probability ``goal_bias``, the other tree's root), extends the active tree by at most
``step_m`` toward it when that segment is collision-free, then greedily connects the other tree
toward the new vertex, step by step, until it reaches it exactly (a checked final segment, so
the trees truly join) or is blocked. Then the trees swap roles.

Once the trees join, the path is by default re-routed through both trees used as a roadmap:
the trees keep growing for ``explore_factor`` times the iterations the join took, then every
vertex is linked to its nearest neighbours within ``roadmap_radius_m`` where that segment is
free, and Dijkstra picks the shortest start-goal route among everything the trees explored.
RRT-Connect's first path often takes a long way round (in a maze, a different corridor), which
no amount of smoothing can undo.

Speed: the sampling loop is compiled with numba. Randomness still comes only from the
``numpy.random.Generator`` passed in: samples are drawn from it in batches and consumed by the
compiled loop in order, so a seed gives the same path every time. Nearest neighbours use a
uniform spatial hash per tree (cells of half a step, searched in growing shells, with a
linear scan for sparse trees). Measured with ``scripts/bench_nn.py`` on 30,000 RRT steps:
0.055 s in monza and 0.016 s in the maze, against 1.1 s for a batched ``scipy.spatial.cKDTree``
plus a linear buffer driven from Python and 0.65-0.70 s for a compiled linear scan.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numba
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from planners.collision import segment_free_kernel
from planners.pipeline import Planner
from planners.problem import Deadline, Problem, Result, Status
from planners.smoothing import SmoothingParams

log = logging.getLogger(__name__)

_FOUND, _OUT_OF_SAMPLES, _FULL = 1, 2, 3
LINEAR_SCAN_BELOW = 64     # vertices: below this a linear scan beats the shell search
MAX_HASH_CELLS = 1 << 20   # per tree
HASH_CELLS_PER_STEP = 2    # hash cells per step; measured on the seed maps: 2-3 beat 1 (monza 0.33 s vs 0.51 s)


@dataclass(frozen=True)
class BiRRTParams:
    """``step_m``: longest extension (metres); ``goal_bias``: probability of sampling the other
    root; ``max_iterations``: extensions before giving up with ``timeout``;
    ``batch``: random samples drawn per batch (the time limit is checked between batches);
    ``roadmap_radius_m``: re-route through both trees with edges up to this long (0 = off)
    to each vertex's ``roadmap_neighbors`` nearest vertices;
    ``explore_factor`` / ``explore_min``: after the trees join, keep growing them for this many
    times the iterations the join took, and at least ``explore_min`` iterations (more of the
    free space for the re-route to choose from)."""

    step_m: float = 1.5
    goal_bias: float = 0.05
    max_iterations: int = 1_000_000
    batch: int = 4096
    roadmap_radius_m: float = 1.5
    roadmap_neighbors: int = 12
    explore_factor: float = 1.0
    explore_min: int = 5000
    smoothing: SmoothingParams = field(default_factory=SmoothingParams)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.step_m) and self.step_m > 0):
            raise ValueError(f"step must be > 0 m, got {self.step_m}")
        if not (0 <= self.goal_bias <= 1):
            raise ValueError(f"goal bias must be in [0, 1], got {self.goal_bias}")
        if self.max_iterations < 1:
            raise ValueError(f"max iterations must be >= 1, got {self.max_iterations}")
        if self.batch < 1:
            raise ValueError(f"batch must be >= 1, got {self.batch}")


# ----------------------------------------------------------------------------------------
# compiled core: two trees in stacked arrays, tree t in P[t, :N[t]]


@numba.njit(cache=True, nogil=True)
def _cell(p, origin, inv_cell, dims):
    i = min(max(int((p[0] - origin[0]) * inv_cell), 0), dims[0] - 1)
    j = min(max(int((p[1] - origin[1]) * inv_cell), 0), dims[1] - 1)
    k = min(max(int((p[2] - origin[2]) * inv_cell), 0), dims[2] - 1)
    return i, j, k


@numba.njit(cache=True, nogil=True)
def _insert(t, x, y, z, parent, P, PAR, NXT, HEAD, N, origin, inv_cell, dims):
    n = N[t]
    P[t, n, 0] = x
    P[t, n, 1] = y
    P[t, n, 2] = z
    PAR[t, n] = parent
    i, j, k = _cell(P[t, n], origin, inv_cell, dims)
    c = (i * dims[1] + j) * dims[2] + k
    NXT[t, n] = HEAD[t, c]
    HEAD[t, c] = n
    N[t] = n + 1
    return n


@numba.njit(cache=True, nogil=True)
def _nearest(t, q, P, NXT, HEAD, N, origin, inv_cell, cell, dims):
    n = N[t]
    best = -1
    best_d = np.inf
    if n < LINEAR_SCAN_BELOW:
        for v in range(n):
            d = (P[t, v, 0] - q[0]) ** 2 + (P[t, v, 1] - q[1]) ** 2 + (P[t, v, 2] - q[2]) ** 2
            if d < best_d:
                best, best_d = v, d
        return best
    ci, cj, ck = _cell(q, origin, inv_cell, dims)
    rmax = max(dims[0], dims[1], dims[2])
    visited = 0
    for r in range(rmax + 1):
        if visited > n:
            # a sparse tree in a big hash: a linear scan is cheaper than more empty shells
            for v in range(n):
                d = (P[t, v, 0] - q[0]) ** 2 + (P[t, v, 1] - q[1]) ** 2 + (P[t, v, 2] - q[2]) ** 2
                if d < best_d:
                    best, best_d = v, d
            return best
        for i in range(max(ci - r, 0), min(ci + r, dims[0] - 1) + 1):
            for j in range(max(cj - r, 0), min(cj + r, dims[1] - 1) + 1):
                edge_ij = abs(i - ci) == r or abs(j - cj) == r
                for k in range(max(ck - r, 0), min(ck + r, dims[2] - 1) + 1):
                    if not edge_ij and abs(k - ck) != r:
                        continue  # interior of the shell: searched in an earlier ring
                    visited += 1
                    v = HEAD[t, (i * dims[1] + j) * dims[2] + k]
                    while v >= 0:
                        d = (P[t, v, 0] - q[0]) ** 2 + (P[t, v, 1] - q[1]) ** 2 + (P[t, v, 2] - q[2]) ** 2
                        if d < best_d:
                            best, best_d = v, d
                        v = NXT[t, v]
        # every vertex outside this shell is at least r cells away from q
        if best >= 0 and best_d <= (r * cell) ** 2:
            break
    return best


@numba.njit(cache=True, nogil=True)
def _steer(a, q, step, out):
    dx, dy, dz = q[0] - a[0], q[1] - a[1], q[2] - a[2]
    dist = math.sqrt(dx * dx + dy * dy + dz * dz)
    if dist <= step:
        out[0], out[1], out[2] = q[0], q[1], q[2]
    else:
        s = step / dist
        out[0], out[1], out[2] = a[0] + dx * s, a[1] + dy * s, a[2] + dz * s


@numba.njit(cache=True, nogil=True)
def _grow(P, PAR, NXT, HEAD, N, origin, inv_cell, cell, dims, boundary, boxes, step, goal_bias,
          samples, coins, state, explore, margin):
    """Consume ``samples`` from ``state[1]``; ``state``: [active tree, cursor, join a, join b, checks].

    Returns _FOUND when the trees join (state[2], state[3] are the joined vertices of trees
    0 and 1), _OUT_OF_SAMPLES, or _FULL when a tree is within ``margin`` of its capacity.
    """
    cap = P.shape[1]
    q_new = np.empty(3)
    target = np.empty(3)
    checks = state[4]
    for s in range(state[1], samples.shape[0]):
        if N[0] > cap - margin or N[1] > cap - margin:
            state[1] = s
            state[4] = checks
            return _FULL
        a = state[0]
        b = 1 - a
        if not explore and coins[s] < goal_bias:
            q = P[b, 0]
        else:
            q = samples[s]
        near = _nearest(a, q, P, NXT, HEAD, N, origin, inv_cell, cell, dims)
        _steer(P[a, near], q, step, q_new)
        state[0] = b
        pa = P[a, near]
        if q_new[0] == pa[0] and q_new[1] == pa[1] and q_new[2] == pa[2]:
            continue
        checks += 1
        if not segment_free_kernel(boundary, boxes, pa[0], pa[1], pa[2], q_new[0], q_new[1], q_new[2]):
            continue
        new = _insert(a, q_new[0], q_new[1], q_new[2], near, P, PAR, NXT, HEAD, N, origin, inv_cell, dims)
        if explore:
            continue
        target[:] = P[a, new]
        cur = _nearest(b, target, P, NXT, HEAD, N, origin, inv_cell, cell, dims)
        while True:
            pc = P[b, cur]
            if pc[0] == target[0] and pc[1] == target[1] and pc[2] == target[2]:
                state[2 + a] = new
                state[2 + b] = cur
                state[1] = s + 1
                state[4] = checks
                return _FOUND
            _steer(pc, target, step, q_new)
            checks += 1
            if not segment_free_kernel(boundary, boxes, pc[0], pc[1], pc[2], q_new[0], q_new[1], q_new[2]):
                break
            cur = _insert(b, q_new[0], q_new[1], q_new[2], cur, P, PAR, NXT, HEAD, N, origin, inv_cell, dims)
    state[1] = samples.shape[0]
    state[4] = checks
    return _OUT_OF_SAMPLES


# ----------------------------------------------------------------------------------------
# planner


class _Trees:
    """Both trees' arrays, grown in Python when the compiled loop runs out of room."""

    def __init__(self, start, goal, boundary, step):
        lo, hi = boundary[:3], boundary[3:]
        extent = np.maximum(hi - lo, 1e-9)
        cell = max(step / HASH_CELLS_PER_STEP, float(np.cbrt(np.prod(extent) / MAX_HASH_CELLS)))
        self.cell = cell
        self.inv_cell = 1.0 / cell
        self.origin = lo.astype(float).copy()
        self.dims = np.maximum(np.ceil(extent / cell).astype(np.int64), 1)
        cap = 1024
        self.P = np.zeros((2, cap, 3))
        self.PAR = np.full((2, cap), -1, dtype=np.int64)
        self.NXT = np.full((2, cap), -1, dtype=np.int64)
        self.HEAD = np.full((2, int(np.prod(self.dims))), -1, dtype=np.int64)
        self.N = np.zeros(2, dtype=np.int64)
        for t, root in enumerate((start, goal)):
            _insert(t, root[0], root[1], root[2], -1, self.P, self.PAR, self.NXT, self.HEAD, self.N,
                    self.origin, self.inv_cell, self.dims)
        # the longest possible connect adds this many vertices in one go
        self.margin = int(np.linalg.norm(extent) / step) + 4

    def grow_capacity(self) -> None:
        cap = self.P.shape[1] * 2
        for name, fill in (("P", 0.0), ("PAR", -1), ("NXT", -1)):
            old = getattr(self, name)
            new = np.full((2, cap) + old.shape[2:], fill, dtype=old.dtype)
            new[:, : old.shape[1]] = old
            setattr(self, name, new)

    def branch(self, t: int, v: int) -> np.ndarray:
        out = []
        while v >= 0:
            out.append(self.P[t, v].copy())
            v = int(self.PAR[t, v])
        return np.array(out)


class BiRRT(Planner):
    """RRT-Connect planner; ``solve(problem, checker=None, rng=...)`` returns a ``Result``.

    ``checker`` (default: the problem's boxes inflated by its clearance) must expose
    ``boundary`` and ``boxes``, which the compiled loop tests exactly, and ``segments_free``.
    """

    name = "birrt"

    def __init__(self, params: BiRRTParams = BiRRTParams()):
        super().__init__(params)

    def describe(self) -> dict:
        return {"step": self.params.step_m, "goal_bias": self.params.goal_bias}

    def search(self, problem: Problem, checker, rng: np.random.Generator, deadline: Deadline) -> Result:
        p = self.params
        boundary = np.ascontiguousarray(checker.boundary, dtype=float)
        boxes = np.ascontiguousarray(checker.boxes, dtype=float).reshape(-1, 6)
        stats = {"expansions": 0, "nodes": 2, "collision_checks": 0, "iterations": 0}
        checks0 = checker.checks
        if checker.segment_free(problem.start, problem.goal):
            stats["collision_checks"] = 1
            return Result(Status.SOLVED, np.array([problem.start, problem.goal]), stats=stats)
        trees = _Trees(problem.start, problem.goal, boundary, p.step_m)
        state = np.zeros(5, dtype=np.int64)
        lo, hi = boundary[:3], boundary[3:]

        def run(iterations: int, explore: bool) -> tuple[int, int]:
            done = 0
            while done < iterations:
                if deadline.expired():
                    return _OUT_OF_SAMPLES, done
                count = min(p.batch, iterations - done)
                samples = rng.uniform(lo, hi, size=(count, 3))
                coins = rng.random(count)
                state[1] = 0
                while True:
                    code = _grow(trees.P, trees.PAR, trees.NXT, trees.HEAD, trees.N, trees.origin,
                                 trees.inv_cell, trees.cell, trees.dims, boundary, boxes, p.step_m,
                                 p.goal_bias, samples, coins, state, explore, trees.margin)
                    if code != _FULL:
                        break
                    trees.grow_capacity()
                if code == _FOUND:
                    return _FOUND, done + int(state[1])
                done += count
            return _OUT_OF_SAMPLES, done

        code, used = run(p.max_iterations, explore=False)
        stats["iterations"] = stats["expansions"] = used
        status = Status.SOLVED if code == _FOUND else Status.TIMEOUT
        path = None
        if status is Status.SOLVED:
            first = trees.branch(0, int(state[2]))[::-1]
            second = trees.branch(1, int(state[3]))
            path = np.vstack([first, second[1:]])  # both branches end at the meeting point
            if p.roadmap_radius_m > 0:
                stats["tree_path_length"] = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
                if p.explore_factor > 0:
                    extra = int(min(max(p.explore_factor * used, p.explore_min), p.max_iterations - used))
                    _, stats["explore_iterations"] = run(extra, explore=True)
                if not deadline.expired():
                    path = self._roadmap_path(trees, path, (int(state[2]), int(state[3])), checker)
        stats["nodes"] = int(trees.N.sum())
        checker.checks += int(state[4])
        stats["collision_checks"] = checker.checks - checks0
        if status is not Status.SOLVED:
            return Result(status, stats=stats)
        path[0], path[-1] = problem.start, problem.goal
        return Result(Status.SOLVED, path, stats=stats)

    def _roadmap_path(self, trees: _Trees, tree_path: np.ndarray, join: tuple[int, int], checker) -> np.ndarray:
        """Shortest start-goal route through both trees plus free short links between vertices.

        ``join``: the vertices of tree 0 and tree 1 where the trees met (the same point).
        """
        n0, n1 = int(trees.N[0]), int(trees.N[1])
        pts = np.vstack([trees.P[0, :n0], trees.P[1, :n1]])
        par = np.concatenate([trees.PAR[0, :n0], np.where(trees.PAR[1, :n1] >= 0, trees.PAR[1, :n1] + n0, -1)])
        child = np.flatnonzero(par >= 0)
        k = min(self.params.roadmap_neighbors + 1, len(pts))
        _, idx = cKDTree(pts).query(pts, k=k, distance_upper_bound=self.params.roadmap_radius_m)
        rows = np.repeat(np.arange(len(pts)), k)
        cols = idx.reshape(-1)
        keep = (cols < len(pts)) & (cols > rows)
        links = np.stack([rows[keep], cols[keep]], axis=1)
        if len(links):
            links = links[checker.segments_free(pts[links[:, 0]], pts[links[:, 1]])]
        edges = np.vstack([links.reshape(-1, 2), np.stack([child, par[child]], axis=1), [[join[0], n0 + join[1]]]])
        w = np.linalg.norm(pts[edges[:, 0]] - pts[edges[:, 1]], axis=1) + 1e-12
        graph = coo_matrix((np.r_[w, w], (np.r_[edges[:, 0], edges[:, 1]], np.r_[edges[:, 1], edges[:, 0]])),
                           shape=(len(pts), len(pts))).tocsr()
        dist, pred = dijkstra(graph, indices=0, return_predecessors=True)
        if not np.isfinite(dist[n0]):
            return tree_path
        route = [n0]
        while route[-1] != 0:
            route.append(int(pred[route[-1]]))
        return pts[route[::-1]].copy()
