"""Bidirectional RRT (RRT-Connect), as in section III.C of the ECE276B course report this
project started from.

Trees grow from the start and from the goal. Each iteration samples uniformly in the boundary
(or, with probability ``goal_bias``, the other tree's root), extends the active tree by at most
``step_m`` toward it when that segment is collision-free, then greedily connects the other tree
toward the new vertex, step by step, until it reaches it exactly (a checked final segment, so
the trees truly join) or is blocked. Then the trees swap roles.

Once the trees join, the path is by default re-routed through both trees used as a roadmap:
A* searches the tree edges plus links from every vertex to its ``roadmap_neighbors`` nearest
vertices within ``roadmap_radius_m`` (a link is checked only when it would shorten a route),
so the path takes the shortest way among everything the trees explored: RRT-Connect's first
path often takes a long way round, which no smoothing can undo. Because a seed's trees may
never enter the shorter corridor at all, the roadmap also holds a coarse lattice route
(``BiRRT._lead``: our A* on a lattice sized to the search, with planes through the openings
narrower than its spacing). Only when the lattice finds nothing do the trees keep growing
for ``explore_factor`` times the iterations the join took and up to ``searches`` independent
RRT-Connect searches (fresh trees, the same random stream) add their trees to that roadmap
(``BiRRT._post_join``). How the defaults were chosen: docs/RESULTS.md, "Bi-RRT defaults" and
"Bi-RRT's tail".

Speed: the sampling loop is compiled with numba. Randomness still comes only from the
``numpy.random.Generator`` passed in: samples are drawn from it in batches and consumed by the
compiled loop in order, so a seed gives the same path every time. Nearest neighbours use a
uniform spatial hash per tree (``planners.nearest``: cells of half a step).
"""
from __future__ import annotations

import logging
import math
from collections import namedtuple
from dataclasses import dataclass

import numba
import numpy as np

from planners.astar import AStar, AStarParams
from planners.collision import checker_arrays, segment_free_kernel
from planners.geometry.boxtree import BoxTree
from planners.geometry.kernels import point_distance
from planners.geometry.lattice import face_orders_of, gap_lattice
from planners.geometry.polyline import path_length
from planners.heap import CLOSED, heap_pop, heap_push
from planners.nearest import cell_index, group_by, hash_grid, insert, k_nearest, nearest
from planners.pipeline import Planner
from planners.problem import Deadline, Problem, ResourceLimit, Result, Stats, Status, check_number
from planners.smoothing import QUICK_SMOOTHING, SmoothingParams

log = logging.getLogger(__name__)

_FOUND, _OUT_OF_SAMPLES, _FULL, _PAUSED = 1, 2, 3, 4
MAX_HASH_CELLS = 1 << 20   # per tree
KNN_SHELLS = 1             # re-route links: the k nearest within the 3x3x3 hash cells around a vertex
MIN_LINK_CELL = 1.0 / 16   # re-route hash cells are at least this fraction of the link radius (dense trees)
ROUTE_SECONDS_PER_VERTEX = 2e-5  # generous bound on the re-route's cost per vertex (5-10x the measured)
HASH_CELLS_PER_STEP = 2    # hash cells per step (2-3 beat 1: docs/RESULTS.md)
INITIAL_CAPACITY = 1024    # vertices per tree before the first doubling
WORK_PER_CALL = 4_000_000  # work units one compiled call may do before the deadline is checked (~5-10 ms)
WORK_PER_CHECK = 100       # ... a segment check counted as this many vertex distances
MAX_EXTENT_M = 1e150       # beyond this squared distances overflow a double


@dataclass(frozen=True)
class BiRRTParams:
    """``step_m``: longest extension (metres); ``goal_bias``: probability of sampling the other
    root; ``max_iterations``: extensions before giving up with ``timeout``;
    ``batch``: random samples drawn per batch (the time limit is checked between batches);
    ``roadmap_radius_m``: re-route through both trees with edges up to this long (0 = off)
    to each vertex's ``roadmap_neighbors`` nearest vertices;
    ``lead_cells`` / ``lead_cells_per_iteration`` / ``lead_cells_per_box`` / ``lead_max_cells`` /
    ``lead_box_cells``: that roadmap also holds a coarse lattice route (``planners.astar`` on a
    lattice of the larger of this many points per iteration of the first search and per box,
    the latter up to ``lead_box_cells``, at least ``lead_cells`` and at most
    ``lead_max_cells``; ``lead_cells`` 0 = none; see ``BiRRT._lead``);
    ``lead_alternative_factor``: that route and one on a lattice of this many times the points
    are alternatives the pipeline tautens too (the shortest wins; 0 = none); ``lead_any_angle``:
    both are searched any-angle (``AStarParams.any_angle``: the way round chosen by nearly
    straight-line costs, not lattice lengths); ``lead_edge_spacings`` / ``lead_edge_points``:
    with them, the routes on the edge lattices (``AStar.edge_route``: a plane beside every box
    face) of these multiples of the lead's spacing, each when it has at most this many points
    (two spacings: on either one alone 2 of 90 held-out forests or bug traps still went the
    longer way, on both none). Only without a lattice
    route: ``explore_factor`` /
    ``explore_min``: after the trees join, keep growing them for this many
    times the iterations the join took, and at least ``explore_min`` iterations (more of the
    free space for the re-route to choose from); ``searches``: at most this many independent
    RRT-Connect searches feed the re-route (see ``BiRRT._post_join``), each later one limited to
    ``search_budget_factor`` times the first one's iterations, a third and later one only when
    more than the fraction ``search_carry`` of the re-routed path's vertices came from the
    newest search; ``max_vertices_per_tree``: give up (``timeout``)
    rather than grow a tree beyond this (about 40 bytes a vertex, twice that in the re-route)."""

    step_m: float = 2.0
    goal_bias: float = 0.05
    max_iterations: int = 1_000_000
    batch: int = 512
    roadmap_radius_m: float = 3.0
    roadmap_neighbors: int = 24
    explore_factor: float = 0.25
    explore_min: int = 100
    lead_cells: int = 1024
    lead_cells_per_iteration: float = 1.0
    lead_cells_per_box: float = 64.0
    lead_box_cells: int = 4096
    lead_max_cells: int = 65536
    lead_alternative_factor: float = 4.0
    lead_any_angle: bool = True
    lead_edge_points: int = 250_000
    lead_edge_spacings: tuple = (1.0, 2.0)
    searches: int = 3
    search_budget_factor: float = 1.5
    search_carry: float = 0.75
    max_vertices_per_tree: int = 8_000_000
    smoothing: SmoothingParams = QUICK_SMOOTHING

    def __post_init__(self) -> None:
        check_number(self.step_m, "step", "m", above=0)
        check_number(self.goal_bias, "goal bias", minimum=0, maximum=1)
        check_number(self.max_iterations, "max iterations", minimum=1, integer=True)
        check_number(self.batch, "batch", minimum=1, integer=True)
        check_number(self.roadmap_radius_m, "roadmap radius", "m", minimum=0)
        check_number(self.roadmap_neighbors, "roadmap neighbours", minimum=1, integer=True)
        check_number(self.explore_factor, "explore factor", minimum=0)
        check_number(self.explore_min, "explore minimum", minimum=0, integer=True)
        check_number(self.lead_cells, "lead cells", minimum=0, integer=True)
        check_number(self.lead_cells_per_iteration, "lead cells per iteration", minimum=0)
        check_number(self.lead_cells_per_box, "lead cells per box", minimum=0)
        check_number(self.lead_box_cells, "lead box cells", minimum=0, integer=True)
        check_number(self.lead_max_cells, "lead max cells", minimum=0, integer=True)
        check_number(self.lead_alternative_factor, "lead alternative factor", minimum=0)
        check_number(self.lead_edge_points, "lead edge points", minimum=0, integer=True)
        for factor in self.lead_edge_spacings:
            check_number(factor, "lead edge spacing", above=0)
        check_number(self.searches, "searches", minimum=1, integer=True)
        check_number(self.search_budget_factor, "search budget factor", above=0)
        check_number(self.search_carry, "search carry", minimum=0, maximum=1)
        check_number(self.max_vertices_per_tree, "max vertices per tree", minimum=INITIAL_CAPACITY, integer=True)


# ----------------------------------------------------------------------------------------
# compiled core: two trees in stacked arrays, tree t in P[t, :N[t]]

# The compiled loop takes the trees as one named bundle (numba compiles the field access away).
# P (2, cap, 3) vertices in m, PAR/NXT (2, cap) parent and hash-chain links, HEAD (2, cells)
# chain heads, N (2,) vertex counts; origin (m), inv_cell (1/m), cell (m) and dims: the hash grid.
Forest = namedtuple("Forest", "P PAR NXT HEAD N origin inv_cell cell dims")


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
def _connect(forest, boundary, tree, step, state, max_work):
    """Greedily connect tree ``state[0]`` toward vertex ``state[6]`` of the other tree, from its
    vertex ``state[7]``, one checked step at a time (resumable: ``state[5]`` is 1 while it runs).

    Returns _FOUND (state[2], state[3] the joined vertices of trees 0 and 1), 0 when blocked,
    _FULL when the tree has no room for the next vertex, _PAUSED when the work ``state[8]``
    reached ``max_work``.
    """
    P, PAR, NXT, HEAD, N, origin, inv_cell, cell, dims = forest
    b = state[0]
    a = 1 - b
    new = state[6]
    cur = state[7]
    cap = P.shape[1]
    q_new = np.empty(3)
    target = P[a, new]
    while True:
        pc = P[b, cur]
        if pc[0] == target[0] and pc[1] == target[1] and pc[2] == target[2]:
            state[2 + a] = new
            state[2 + b] = cur
            state[5] = 0
            return _FOUND
        if N[b] >= cap or state[8] >= max_work:
            state[7] = cur
            return _FULL if N[b] >= cap else _PAUSED
        _steer(pc, target, step, q_new)
        state[4] += 1
        state[8] += WORK_PER_CHECK
        if not segment_free_kernel(boundary, tree, pc[0], pc[1], pc[2], q_new[0], q_new[1], q_new[2]):
            state[5] = 0
            return 0
        cur = insert(b, q_new[0], q_new[1], q_new[2], cur, P, PAR, NXT, HEAD, N, origin, inv_cell, dims)


@numba.njit(cache=True, nogil=True)
def _grow(forest, boundary, tree, step, goal_bias, uniforms, state, explore, max_work):
    """Consume ``uniforms`` (count, 4) from ``state[1]``: columns 0-2 become a sample in the
    boundary, column 3 decides the goal bias. ``state``: [active tree, cursor, join a, join b,
    checks, connecting, connect target, connect vertex, work] (see ``_connect``); work counts
    the vertices and hash cells looked at plus WORK_PER_CHECK per segment check.

    Returns _FOUND when the trees join (state[2], state[3] are the joined vertices of trees
    0 and 1), _OUT_OF_SAMPLES, _FULL when a tree needs more room, or _PAUSED once the work
    reaches ``max_work``; a call after _FULL or _PAUSED resumes exactly where it stopped.
    """
    P, PAR, NXT, HEAD, N, origin, inv_cell, cell, dims = forest
    cap = P.shape[1]
    q_new = np.empty(3)
    sample = np.empty(3)
    if state[5]:
        code = _connect(forest, boundary, tree, step, state, max_work)
        if code != 0:
            return code
    for s in range(state[1], uniforms.shape[0]):
        if N[0] >= cap or N[1] >= cap or state[8] >= max_work:
            state[1] = s
            return _FULL if N[0] >= cap or N[1] >= cap else _PAUSED
        a = state[0]
        b = 1 - a
        if not explore and uniforms[s, 3] < goal_bias:
            q = P[b, 0]
        else:
            for d in range(3):
                sample[d] = boundary[d] + uniforms[s, d] * (boundary[d + 3] - boundary[d])
            q = sample
        near = nearest(a, q, P, NXT, HEAD, N, origin, inv_cell, cell, dims, state)
        _steer(P[a, near], q, step, q_new)
        state[0] = b
        pa = P[a, near]
        if q_new[0] == pa[0] and q_new[1] == pa[1] and q_new[2] == pa[2]:
            continue
        state[4] += 1
        state[8] += WORK_PER_CHECK
        if not segment_free_kernel(boundary, tree, pa[0], pa[1], pa[2], q_new[0], q_new[1], q_new[2]):
            continue
        new = insert(a, q_new[0], q_new[1], q_new[2], near, P, PAR, NXT, HEAD, N, origin, inv_cell, dims)
        if explore:
            continue
        state[5] = 1
        state[6] = new
        state[7] = nearest(b, P[a, new], P, NXT, HEAD, N, origin, inv_cell, cell, dims, state)
        state[1] = s + 1
        code = _connect(forest, boundary, tree, step, state, max_work)
        if code != 0:
            return code
    state[1] = uniforms.shape[0]
    return _OUT_OF_SAMPLES


@numba.njit(cache=True, nogil=True)
def _roadmap_route(pts, par, start, goal, join_a, join_b, boundary, tree, radius, k, shells, max_cells):
    """Shortest start-goal route through the trees plus free short links between vertices.

    ``pts`` (n, 3): the trees' vertices; ``par``: tree parents (-1 at the roots);
    ``join_a[j]`` / ``join_b[j]``: vertex pairs (the same point) where two trees met.
    The roadmap: tree edges, the join, and links from each vertex to its ``k`` nearest vertices
    within ``radius`` metres (among the cells up to ``shells`` away: see ``_k_nearest``),
    searched with A*; a link is checked only when it would improve its end's cost, so only a
    small part of the roadmap is ever checked. Returns (vertex indices start..goal, checks);
    empty when the goal is unreachable.
    """
    n = pts.shape[0]
    child_start, children = group_by(par, n)
    # vertices hashed into cells of about k/8 vertices each if they filled the boundary evenly,
    # never above the radius
    lo = boundary[:3].copy()
    volume = 1.0
    for d in range(3):
        volume *= max(boundary[d + 3] - boundary[d], 1e-9)
    cell, dims = hash_grid(boundary, min(max(0.5 * (volume * k / n) ** (1.0 / 3.0), radius * MIN_LINK_CELL), radius),
                            max_cells)
    inv = 1.0 / cell
    cell_of = np.empty(n, dtype=np.int64)
    for v in range(n):
        cell_of[v] = cell_index(pts[v], lo, inv, dims)
    cell_start, members = group_by(cell_of, dims[0] * dims[1] * dims[2])
    # A* with the Euclidean distance to the goal (consistent, so no vertex is reopened)
    g = np.empty(n)
    pred = np.full(n, -1, dtype=np.int64)
    heap_node = np.empty(n, dtype=np.int64)
    heap_key = np.empty(n)
    heap_pos = np.zeros(n, dtype=np.int64)
    best_v = np.empty(k, dtype=np.int64)
    best_d = np.empty(k)
    checks = 0
    gp = pts[goal]
    g[start] = 0.0
    size = heap_push(heap_node, heap_key, heap_pos, 0, start, point_distance(pts[start], gp))
    found = False
    while size > 0:
        u, size = heap_pop(heap_node, heap_key, heap_pos, size)
        if u == goal:
            found = True
            break
        pu = pts[u]
        # tree edges (free by construction): children, the parent, then the joins
        last = child_start[u + 1]
        for e in range(child_start[u], last + 1 + join_a.shape[0]):
            if e < last:
                v = children[e]
            elif e == last:
                v = par[u]
            else:
                j = e - last - 1
                v = join_b[j] if u == join_a[j] else (join_a[j] if u == join_b[j] else -1)
            if v < 0 or heap_pos[v] == CLOSED:
                continue
            gv = g[u] + point_distance(pu, pts[v])
            if heap_pos[v] == 0 or gv < g[v]:
                g[v] = gv
                pred[v] = u
                size = heap_push(heap_node, heap_key, heap_pos, size, v, gv + point_distance(pts[v], gp))
        # links, checked only when they would improve a vertex's cost
        for s in range(k_nearest(u, pts, k, radius, shells, lo, inv, cell, dims, cell_start, members, best_v, best_d)):
            v = best_v[s]
            if heap_pos[v] == CLOSED:
                continue
            gv = g[u] + math.sqrt(best_d[s])
            if heap_pos[v] != 0 and gv >= g[v]:
                continue
            checks += 1
            if not segment_free_kernel(boundary, tree, pu[0], pu[1], pu[2], pts[v, 0], pts[v, 1], pts[v, 2]):
                continue
            g[v] = gv
            pred[v] = u
            size = heap_push(heap_node, heap_key, heap_pos, size, v, gv + point_distance(pts[v], gp))
    if not found:
        return np.empty(0, dtype=np.int64), checks
    count = 1
    v = goal
    while v != start:
        v = pred[v]
        count += 1
    route = np.empty(count, dtype=np.int64)
    v = goal
    for s in range(count - 1, -1, -1):
        route[s] = v
        v = pred[v]
    return route, checks


@numba.njit(cache=True, nogil=True)
def _new_trees(start, goal, boundary, step, cells_per_step, max_cells, capacity):
    """Empty trees rooted at start and goal, with a hash of cells of ``step / cells_per_step``
    (larger when the boundary would need more than ``max_cells``). Only the first N[t] entries
    of P, PAR and NXT are ever read (``_insert`` writes them), so they start uninitialised."""
    cell, dims = hash_grid(boundary, step / cells_per_step, max_cells)
    P = np.empty((2, capacity, 3))
    PAR = np.empty((2, capacity), dtype=np.int64)
    NXT = np.empty((2, capacity), dtype=np.int64)
    HEAD = np.full((2, dims[0] * dims[1] * dims[2]), -1, dtype=np.int64)
    N = np.zeros(2, dtype=np.int64)
    origin = boundary[:3].copy()
    inv_cell = 1.0 / cell
    insert(0, start[0], start[1], start[2], -1, P, PAR, NXT, HEAD, N, origin, inv_cell, dims)
    insert(1, goal[0], goal[1], goal[2], -1, P, PAR, NXT, HEAD, N, origin, inv_cell, dims)
    return P, PAR, NXT, HEAD, N, origin, dims, cell


@numba.njit(cache=True, nogil=True)
def _stack_trees(P, PAR, N):
    """Both trees' vertices in one array (tree 1 after tree 0) and their parents renumbered."""
    n0, n1 = N[0], N[1]
    pts = np.empty((n0 + n1, 3))
    par = np.empty(n0 + n1, dtype=np.int64)
    for v in range(n0):
        pts[v] = P[0, v]
        par[v] = PAR[0, v]
    for v in range(n1):
        pts[n0 + v] = P[1, v]
        par[n0 + v] = PAR[1, v] + n0 if PAR[1, v] >= 0 else -1
    return pts, par


@numba.njit(cache=True, nogil=True)
def _branch(P, PAR, v):
    count = 0
    u = v
    while u >= 0:
        count += 1
        u = PAR[u]
    out = np.empty((count, 3))
    for i in range(count):
        out[i] = P[v]
        v = PAR[v]
    return out


# ----------------------------------------------------------------------------------------
# planner


class _Trees:
    """Both trees' arrays, grown in Python when the compiled loop runs out of room."""

    def __init__(self, start, goal, boundary, step):
        (self.P, self.PAR, self.NXT, self.HEAD, self.N, self.origin, self.dims,
         self.cell) = _new_trees(np.asarray(start, dtype=float), np.asarray(goal, dtype=float),
                                 np.asarray(boundary, dtype=float), float(step), HASH_CELLS_PER_STEP,
                                 MAX_HASH_CELLS, INITIAL_CAPACITY)
        self.inv_cell = 1.0 / self.cell
        # [active tree, sample cursor, join a, join b, checks, connecting, target, vertex, work]
        self.state = np.zeros(9, dtype=np.int64)
        self.joined = False

    def path(self) -> np.ndarray:
        """Start to goal through the join (both branches end at the meeting point)."""
        a, b = int(self.state[2]), int(self.state[3])
        return np.vstack([self.branch(0, a)[::-1], self.branch(1, b)[1:]])

    @property
    def capacity(self) -> int:
        return int(self.P.shape[1])

    def grow_capacity(self) -> None:
        cap = self.P.shape[1] * 2
        for name, fill in (("P", 0.0), ("PAR", -1), ("NXT", -1)):
            old = getattr(self, name)
            new = np.full((2, cap) + old.shape[2:], fill, dtype=old.dtype)
            new[:, : old.shape[1]] = old
            setattr(self, name, new)

    def forest(self) -> Forest:
        return Forest(self.P, self.PAR, self.NXT, self.HEAD, self.N, self.origin, self.inv_cell, self.cell, self.dims)

    def branch(self, t: int, v: int) -> np.ndarray:
        """Vertices from v of tree t up to its root."""
        return _branch(self.P[t], self.PAR[t], v)

    def grow(self, iterations: int, explore: bool, p: BiRRTParams, boundary, tree, rng: np.random.Generator,
             deadline: Deadline, stats: Stats) -> tuple[int, int]:
        """Run up to ``iterations`` RRT-Connect iterations (or pure extensions when ``explore``);
        returns (_FOUND or _OUT_OF_SAMPLES, iterations used). Samples come from ``rng`` in
        batches; the deadline is checked between compiled calls of bounded work."""
        state = self.state
        done = 0
        while done < iterations:
            if deadline.expired():
                return _OUT_OF_SAMPLES, done
            count = min(p.batch, iterations - done)
            uniforms = rng.random((count, 4))
            state[1] = 0
            while True:
                code = _grow(self.forest(), boundary, tree, p.step_m, p.goal_bias, uniforms, state, explore,
                             int(state[8]) + WORK_PER_CALL)
                if code == _FULL:
                    if 2 * self.capacity > p.max_vertices_per_tree:
                        log.info("Bi-RRT: a tree holds %d vertices (limit %d); giving up", self.capacity,
                                 p.max_vertices_per_tree)
                        stats.extra["tree_full"] = True
                        return _OUT_OF_SAMPLES, done
                    self.grow_capacity()
                elif code != _PAUSED:
                    break
                elif deadline.expired():
                    return _OUT_OF_SAMPLES, done
            if code == _FOUND:
                self.joined = True
                return _FOUND, done + int(state[1])
            done += count
        return _OUT_OF_SAMPLES, done


class BiRRT(Planner):
    """RRT-Connect with a re-route (see the module docstring); the compiled loop tests the
    checker's ``boxes`` exactly."""

    name = "birrt"
    reported = {"step": "step_m", "goal_bias": "goal_bias"}
    Params = BiRRTParams

    def preflight(self, problem: Problem) -> None:
        """Refuse a boundary so large that squared distances between samples would overflow."""
        extent = float(np.max(np.asarray(problem.map.boundary[3:], float) - problem.map.boundary[:3]))
        if not extent <= MAX_EXTENT_M:
            raise ResourceLimit(f"the boundary is {extent:.3g} m across: too large for Bi-RRT's distance "
                                f"arithmetic (limit {MAX_EXTENT_M:g} m)")

    def search(self, problem: Problem, checker, rng: np.random.Generator, deadline: Deadline) -> Result:
        p = self.params
        boundary, tree = checker_arrays(checker)
        stats = Stats(nodes=2)
        self.preflight(problem)
        checks0 = checker.checks
        if checker.segment_free(problem.start, problem.goal):
            stats.collision_checks = 1
            return Result(Status.SOLVED, np.array([problem.start, problem.goal]), stats=stats)
        forest = [_Trees(problem.start, problem.goal, boundary, p.step_m)]
        code, used = forest[0].grow(p.max_iterations, False, p, boundary, tree, rng, deadline, stats)
        stats.expansions = used
        path = None
        alternatives: list = []
        if code == _FOUND:
            path = self._post_join(forest, used, problem, checker, boundary, tree, rng, deadline, stats, alternatives)
        stats.nodes = int(sum(t.N.sum() for t in forest))
        checker.checks += int(sum(t.state[4] for t in forest))
        stats.collision_checks = checker.checks - checks0
        if path is None:
            budget = (f"the {problem.time_limit_s:g} s time limit" if deadline.expired()
                      else f"the budget of {p.max_iterations} iterations")
            stats.extra["message"] = (f"the trees did not connect within {budget} ({stats.expansions} iterations, "
                                      f"{stats.nodes} nodes): there may be no path, or a narrow one")
            return Result(Status.TIMEOUT, stats=stats)
        path[0], path[-1] = problem.start, problem.goal
        return Result(Status.SOLVED, path, stats=stats, alternatives=alternatives)

    def _post_join(self, forest: list, used: int, problem: Problem, checker, boundary, tree, rng,
                   deadline: Deadline, stats: Stats, alternatives: list) -> np.ndarray:
        """The first trees' path, improved through a roadmap of everything known: with a coarse
        lattice route (``_lead``), the first trees and that route; without one, the first trees
        grown further and more independent searches while each finds a shorter way.

        Why: a bad seed's trees take the long way round and never enter the shorter corridor,
        so no amount of growing them (or smoothing) finds it. The lattice route knows the
        shortest way round at its resolution, for a fraction of the search's cost. Without it
        (a lattice too coarse for the passages, or no time), fresh pairs of trees are the second
        opinion: they find the other corridor with the same odds as any seed. The second search
        always runs; a further one only when the newest search carried most of the re-routed
        path, because then the searches disagreed and another opinion pays. One re-route per
        search, over the union of all trees so far. The lattice routes (this one and a finer one)
        go into ``alternatives``: where two ways round are close, the coarse lattice may prefer
        the one that tightens to the longer path."""
        p = self.params
        first = forest[0]
        path = first.path()
        if p.roadmap_radius_m <= 0:
            return path
        stats.extra["tree_path_length"] = path_length(path)
        lead = self._lead(problem, checker, used, deadline, stats)
        if lead is not None:
            forest.append(lead)
            allowed = 1
            alternatives += self._alternatives(problem, checker, used, deadline, lead, stats)
        else:
            allowed = p.searches
            if p.explore_factor > 0:
                extra = int(min(max(p.explore_factor * used, p.explore_min), p.max_iterations - used))
                _, stats.extra["explore_iterations"] = first.grow(extra, True, p, boundary, tree, rng, deadline,
                                                                  stats)
        searches, best = 1, None
        while True:
            more = searches < allowed and not deadline.expired()
            if more:
                other = _Trees(problem.start, problem.goal, boundary, p.step_m)
                budget = int(min(p.search_budget_factor * used + p.explore_min, p.max_iterations))
                code, n = other.grow(budget, False, p, boundary, tree, rng, deadline, stats)
                stats.expansions += n
                searches += 1
                forest.append(other)   # even unjoined, its trees hang from the start and the goal
            found = self._route(forest, checker, boundary, tree, deadline)
            if found is None and more:   # no time to route the new trees: route without them
                forest.pop()
                found = self._route(forest, checker, boundary, tree, deadline)
                more = False
            if found is None:
                break
            best, newest = found
            # the newest search carried the route: the searches disagree, and another opinion pays
            if not more or code != _FOUND or newest <= p.search_carry:
                break
        stats.extra["rerouted"] = best is not None
        stats.extra["searches"] = searches
        if best is None:
            log.info("Bi-RRT: no time left to re-route; keeping the trees' path")
            return path
        return best

    def _alternatives(self, problem: Problem, checker, used: int, deadline: Deadline, lead: "_Chain",
                      stats: Stats) -> list:
        """The lattice route, one on a lattice ``lead_alternative_factor`` times as fine and the
        routes on the edge lattices (``lead_edge_spacings``, ``AStar.edge_route``): paths for the
        pipeline to tauten too (none when the factor is 0)."""
        p = self.params
        if p.lead_alternative_factor <= 0:
            return []
        out = [lead.P[0].copy()]
        finer = self._lead(problem, checker, used, deadline, Stats(), p.lead_alternative_factor)
        if finer is not None:
            out.append(finer.P[0].copy())
        edge_search = AStar(AStarParams(expansions_per_slice=20_000, edge_points=p.lead_edge_points,
                                        smoothing=SmoothingParams(enabled=False)))
        level = Stats()
        for factor in p.lead_edge_spacings:
            out += edge_search.edge_route(problem, checker, factor * stats.extra["lead_resolution_m"], deadline, level)
        if level.expansions:
            stats.extra["edge_expansions"] = level.expansions
        return out

    def _lead(self, problem: Problem, checker, used: int, deadline: Deadline, stats: Stats, factor: float = 1.0):
        """A coarse lattice route from start to goal as a chain for the roadmap, or None.

        Why a lattice: a bad seed's trees never enter the shorter corridor, and more random
        searches find it only with the odds of any seed, each at the cost of the first. A
        lattice search sees every corridor its points reach, for a fraction of that.

        Its size: ``lead_cells_per_iteration`` points per iteration the first search took, or
        ``lead_cells_per_box`` per box (up to ``lead_box_cells``) when that is more (the
        structure it must resolve), between ``lead_cells`` and ``lead_max_cells``: a search that
        needed many iterations met narrow passages, and the lattice search costs about 0.3 us a
        point against 1.5-3 us an iteration, so the lead stays a fraction of the search.

        An opening narrower than the spacing may hold no lattice point, so a plane goes through
        the middle of every such gap between two facing boxes or a box and the boundary
        (``planners.astar.gap_lattice``, on the checker's boxes, pieces of one box merged),
        except on an axis with more such gaps than planes, or too many box pairs that close
        (clutter), at any box count. Every edge is checked exactly, so the
        chain is as free as a tree edge. None when it is off, finds nothing or runs out of time."""
        p = self.params
        if p.lead_cells <= 0 or deadline.expired():
            return None
        by_boxes = min(p.lead_cells_per_box * len(checker.boxes), p.lead_box_cells)
        cells = factor * min(max(p.lead_cells_per_iteration * used, by_boxes, p.lead_cells),
                             max(p.lead_max_cells, p.lead_cells))
        boundary, _ = checker_arrays(checker)
        r = lead_spacing(boundary[3:] - boundary[:3], cells)
        lat, planes = gap_lattice(boundary, checker.boxes, r, deadline, face_orders_of(checker))
        if lat is None:
            return None
        lead_stats = Stats()
        # small slices: the time limit is checked every few milliseconds
        lattice_search = AStar(AStarParams(expansions_per_slice=20_000, smoothing=SmoothingParams(enabled=False)))
        res = lattice_search.search_lattice(problem, checker, lat, deadline, lead_stats, r if planes == 0 else None,
                                            p.lead_any_angle)
        stats.extra["lead_resolution_m"] = r
        if not res.ok:
            log.info("Bi-RRT: no coarse lattice route (%s at %.3g m)", res.status.value, r)
            return None
        stats.extra["lead_length"] = path_length(res.path)
        return _Chain(res.path)

    def _route(self, forest: list, checker, boundary: np.ndarray, tree: BoxTree, deadline: Deadline):
        """The shortest start-goal route through all the trees of ``forest`` used as one roadmap
        (``_roadmap_route``) and the fraction of its vertices that come from the newest search;
        None when it would not fit in the time left."""
        pts, par, join_a, join_b, goal = _union(forest)
        newest_from = len(pts) - int(forest[-1].N.sum())
        # the re-route runs in one compiled call: start it only if it fits in the limit
        if deadline.remaining() <= ROUTE_SECONDS_PER_VERTEX * float(len(pts)):
            return None
        route, checks = _roadmap_route(pts, par, 0, goal, join_a, join_b, boundary, tree,
                                       float(self.params.roadmap_radius_m), int(self.params.roadmap_neighbors),
                                       KNN_SHELLS, MAX_HASH_CELLS)
        checker.checks += int(checks)
        if not len(route):
            return forest[0].path(), 0.0
        inner = route[1:-1]
        newest = float(np.mean(inner >= newest_from)) if len(forest) > 1 and len(inner) else 0.0
        return pts[route].copy(), newest


def lead_spacing(extent: np.ndarray, cells: float) -> float:
    """Lattice spacing (m) giving about ``cells`` points over a boundary of ``extent`` (m, (3,)):
    an axis shorter than the spacing gets one layer, and the others share the points."""
    ext = np.sort(np.maximum(np.asarray(extent, float), 1e-9))[::-1]
    for k in (3, 2, 1):
        r = float(np.prod(ext[:k]) / cells) ** (1.0 / k)
        if ext[k - 1] >= r:
            break
    while np.prod(np.floor(ext / r) + 1) > 4 * cells:   # rounding up on every axis
        r *= 1.25
    return r


class _Chain:
    """A free path start..goal in the shape of a joined pair of trees, for ``_union``: tree 0 is
    the path (each vertex the parent of the next, the goal last), tree 1 the goal alone."""

    def __init__(self, path: np.ndarray):
        n = len(path)
        self.P = np.zeros((2, n, 3))
        self.P[0] = path
        self.P[1, 0] = path[-1]
        self.PAR = np.full((2, n), -1, dtype=np.int64)
        self.PAR[0, 1:] = np.arange(n - 1)
        self.N = np.array([n, 1], dtype=np.int64)
        self.state = np.zeros(9, dtype=np.int64)
        self.state[2] = n - 1   # the join: the path's last vertex and tree 1's root, both the goal
        self.joined = True


def _union(forest: list):
    """All trees of several searches as one roadmap: (points, parents, join pairs, goal vertex).

    The first search's roots are the start (vertex 0) and the goal; every later search's roots
    (the same two points) hang from them by zero-length tree edges."""
    pieces, parents, ja, jb = [], [], [], []
    offset, goal = 0, 0
    for i, t in enumerate(forest):
        pts, par = _stack_trees(t.P, t.PAR, t.N)
        n0 = int(t.N[0])
        par = np.where(par >= 0, par + offset, -1)
        if i == 0:
            goal = n0
        else:
            par[0], par[n0] = 0, goal
        if t.joined:
            ja.append(offset + int(t.state[2]))
            jb.append(offset + n0 + int(t.state[3]))
        pieces.append(pts)
        parents.append(par)
        offset += len(pts)
    return (np.concatenate(pieces), np.concatenate(parents), np.array(ja, dtype=np.int64),
            np.array(jb, dtype=np.int64), goal)
