"""Bidirectional RRT (RRT-Connect), as in section III.C of the ECE276B course report this
project started from.

Trees grow from the start and from the goal. Each iteration samples uniformly in the boundary
(or, with probability ``goal_bias``, the other tree's root), extends the active tree by at most
``step_m`` toward it when that segment is collision-free, then greedily connects the other tree
toward the new vertex, step by step, until it reaches it exactly (a checked final segment, so
the trees truly join) or is blocked. Then the trees swap roles.

Once the trees join, the path is by default re-routed through both trees used as a roadmap:
the trees keep growing for ``explore_factor`` times the iterations the join took, then A*
searches the tree edges plus links from every vertex to its ``roadmap_neighbors`` nearest
vertices within ``roadmap_radius_m`` (a link is checked only when it would shorten a route),
so the path takes the shortest way among everything the trees explored. RRT-Connect's first
path often takes a long way round (in a maze, a different corridor), which no amount of
smoothing can undo. The re-route can only use what the trees explored: on the maze 6 of seeds
0-20 still end in the other corridor (1.27x the best length), on the room 3 of 21 go round
(1.4x). Use A* when the shortest path matters more than the time.

Defaults, measured on the seven seed maps over seeds 0-4 and 0-10 (``scripts/benchmark.py``,
see docs/RESULTS.md): ``step_m`` 2 m reached the first join fastest (1.5 m and 3 m were
10-50 % slower on maze or monza); a quarter more iterations of exploration (at least 100) and
links to 24 neighbours within 3 m keep the median length within 4 % of the best known on every
map (room, whose trees join after a hundred iterations, needs the minimum); the quick smoothing
preset ``QUICK_SMOOTHING`` costs 0.05-0.3 ms where the thorough default costs 0.3-10 ms, for
paths 0-3 % longer. ``goal_bias`` 0-0.1 made no difference beyond noise (11 seeds; 0.2 was 30 %
slower on the maze), so it stays at 0.05; ``max_iterations`` is far above the
most any seed map needed (37,000 on the maze).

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
from dataclasses import dataclass

import numba
import numpy as np
from planners.collision import BoxTree, checker_arrays, point_distance, segment_free_kernel
from planners.heap import CLOSED, heap_pop, heap_push
from planners.pipeline import Planner
from planners.problem import Deadline, Problem, ResourceLimit, Result, Status, check_number, path_length
from planners.smoothing import QUICK_SMOOTHING, SmoothingParams

log = logging.getLogger(__name__)

_FOUND, _OUT_OF_SAMPLES, _FULL, _PAUSED = 1, 2, 3, 4
LINEAR_SCAN_BELOW = 64     # vertices: below this a linear scan beats the shell search
MAX_HASH_CELLS = 1 << 20   # per tree
KNN_SHELLS = 1             # re-route links: the k nearest within the 3x3x3 hash cells around a vertex
ROUTE_SECONDS_PER_VERTEX = 2e-5  # generous bound on the re-route's cost (measured 2-4 us a vertex)
HASH_CELLS_PER_STEP = 2    # hash cells per step; measured on the seed maps: 2-3 beat 1 (monza 0.33 s vs 0.51 s)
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
    ``explore_factor`` / ``explore_min``: after the trees join, keep growing them for this many
    times the iterations the join took, and at least ``explore_min`` iterations (more of the
    free space for the re-route to choose from); ``max_vertices_per_tree``: give up (``timeout``)
    rather than grow a tree beyond this (about 40 bytes a vertex, twice that in the re-route)."""

    step_m: float = 2.0
    goal_bias: float = 0.05
    max_iterations: int = 1_000_000
    batch: int = 512
    roadmap_radius_m: float = 3.0
    roadmap_neighbors: int = 24
    explore_factor: float = 0.25
    explore_min: int = 100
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
        check_number(self.max_vertices_per_tree, "max vertices per tree", minimum=INITIAL_CAPACITY, integer=True)


# ----------------------------------------------------------------------------------------
# compiled core: two trees in stacked arrays, tree t in P[t, :N[t]]


@numba.njit(cache=True, nogil=True)
def _cell(p, origin, inv_cell, dims):
    i = min(max(int((p[0] - origin[0]) * inv_cell), 0), dims[0] - 1)
    j = min(max(int((p[1] - origin[1]) * inv_cell), 0), dims[1] - 1)
    k = min(max(int((p[2] - origin[2]) * inv_cell), 0), dims[2] - 1)
    return i, j, k


@numba.njit(cache=True, nogil=True)
def _cell_index(p, origin, inv_cell, dims):
    i, j, k = _cell(p, origin, inv_cell, dims)
    return (i * dims[1] + j) * dims[2] + k


@numba.njit(cache=True, nogil=True)
def _hash_grid(boundary, cell, max_cells):
    """Cells of at least ``cell`` metres over the boundary, made larger where more than
    ``max_cells`` would be needed (axes shorter than a cell count once). Returns (cell, dims (3,))."""
    ext = np.empty(3)
    for d in range(3):
        ext[d] = max(boundary[d + 3] - boundary[d], 1e-9)
    for _ in range(3):
        # spread max_cells over the axes longer than a cell (in logs: the volume may overflow)
        log_volume = 0.0
        count = 0
        for d in range(3):
            if ext[d] > cell:
                log_volume += math.log(ext[d])
                count += 1
        if count == 0:
            break
        cell = max(cell, math.exp((log_volume - math.log(max_cells)) / count))
    dims = np.empty(3, dtype=np.int64)
    for d in range(3):
        dims[d] = max(min(int(math.ceil(ext[d] / cell)), max_cells), 1)
    return cell, dims


@numba.njit(cache=True, nogil=True)
def _group_by(keys, groups):
    """Indices 0..len(keys)-1 grouped by key (keys < 0 left out), in CSR form: group g holds
    members[start[g]:start[g + 1]]."""
    start = np.zeros(groups + 1, dtype=np.int64)
    for v in range(keys.shape[0]):
        if keys[v] >= 0:
            start[keys[v] + 1] += 1
    for g in range(groups):
        start[g + 1] += start[g]
    fill = start[:-1].copy()
    members = np.empty(max(start[groups], 1), dtype=np.int64)
    for v in range(keys.shape[0]):
        if keys[v] >= 0:
            members[fill[keys[v]]] = v
            fill[keys[v]] += 1
    return start, members


@numba.njit(cache=True, nogil=True)
def _insert(t, x, y, z, parent, P, PAR, NXT, HEAD, N, origin, inv_cell, dims):
    n = N[t]
    P[t, n, 0] = x
    P[t, n, 1] = y
    P[t, n, 2] = z
    PAR[t, n] = parent
    c = _cell_index(P[t, n], origin, inv_cell, dims)
    NXT[t, n] = HEAD[t, c]
    HEAD[t, c] = n
    N[t] = n + 1
    return n


@numba.njit(cache=True, nogil=True, inline="always")
def _scan(t, c, q, P, NXT, HEAD, best, best_d):
    """The vertices of tree t hashed into cell c against the best so far."""
    v = HEAD[t, c]
    while v >= 0:
        d = (P[t, v, 0] - q[0]) ** 2 + (P[t, v, 1] - q[1]) ** 2 + (P[t, v, 2] - q[2]) ** 2
        if d < best_d:
            best, best_d = v, d
        v = NXT[t, v]
    return best, best_d


@numba.njit(cache=True, nogil=True)
def _nearest(t, q, P, NXT, HEAD, N, origin, inv_cell, cell, dims, state):
    """Nearest vertex of tree t to q, searching hash shells of growing radius r (cells).

    Only the cells on a shell's surface (clipped to the grid) are visited, so a long, thin grid
    costs O(r) a shell, not O(r^2). Adds the vertices and cells it looked at to ``state[8]``."""
    n = N[t]
    best = -1
    best_d = np.inf
    if n < LINEAR_SCAN_BELOW:
        state[8] += n
        for v in range(n):
            d = (P[t, v, 0] - q[0]) ** 2 + (P[t, v, 1] - q[1]) ** 2 + (P[t, v, 2] - q[2]) ** 2
            if d < best_d:
                best, best_d = v, d
        return best
    ci, cj, ck = _cell(q, origin, inv_cell, dims)
    d0, d1, d2 = dims[0], dims[1], dims[2]
    rmax = max(d0, d1, d2)
    visited = 0
    for r in range(rmax + 1):
        if visited > n:
            # a sparse tree in a big hash: a linear scan is cheaper than more empty shells
            state[8] += visited + n
            for v in range(n):
                d = (P[t, v, 0] - q[0]) ** 2 + (P[t, v, 1] - q[1]) ** 2 + (P[t, v, 2] - q[2]) ** 2
                if d < best_d:
                    best, best_d = v, d
            return best
        i_lo, i_hi = max(ci - r, 0), min(ci + r, d0 - 1)
        j_lo, j_hi = max(cj - r, 0), min(cj + r, d1 - 1)
        k_lo, k_hi = max(ck - r, 0), min(ck + r, d2 - 1)
        k_faces = ck - r >= 0 or ck + r <= d2 - 1
        jk_faces = cj - r >= 0 or cj + r <= d1 - 1 or k_faces
        i = i_lo
        while i <= i_hi:
            if abs(i - ci) == r:  # an x face of the shell: the whole clipped square
                for j in range(j_lo, j_hi + 1):
                    for k in range(k_lo, k_hi + 1):
                        best, best_d = _scan(t, (i * d1 + j) * d2 + k, q, P, NXT, HEAD, best, best_d)
                        visited += 1
            elif jk_faces:
                j = j_lo
                while j <= j_hi:
                    if abs(j - cj) == r:
                        for k in range(k_lo, k_hi + 1):
                            best, best_d = _scan(t, (i * d1 + j) * d2 + k, q, P, NXT, HEAD, best, best_d)
                            visited += 1
                    else:
                        if ck - r >= 0:
                            best, best_d = _scan(t, (i * d1 + j) * d2 + ck - r, q, P, NXT, HEAD, best, best_d)
                            visited += 1
                        if ck + r <= d2 - 1:
                            best, best_d = _scan(t, (i * d1 + j) * d2 + ck + r, q, P, NXT, HEAD, best, best_d)
                            visited += 1
                        if not k_faces:  # nothing more in this row until the far y face
                            j = cj + r if j < cj + r else j_hi + 1
                            continue
                    j += 1
            else:  # nothing between the two x faces lies on the shell inside the grid
                i = ci + r if i < ci + r else i_hi + 1
                continue
            i += 1
        # every vertex outside this shell is at least r cells away from q
        if best >= 0 and best_d <= (r * cell) ** 2:
            break
    state[8] += visited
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
def _connect(P, PAR, NXT, HEAD, N, origin, inv_cell, cell, dims, boundary, tree, step, state, max_work):
    """Greedily connect tree ``state[0]`` toward vertex ``state[6]`` of the other tree, from its
    vertex ``state[7]``, one checked step at a time (resumable: ``state[5]`` is 1 while it runs).

    Returns _FOUND (state[2], state[3] the joined vertices of trees 0 and 1), 0 when blocked,
    _FULL when the tree has no room for the next vertex, _PAUSED when the work ``state[8]``
    reached ``max_work``.
    """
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
        cur = _insert(b, q_new[0], q_new[1], q_new[2], cur, P, PAR, NXT, HEAD, N, origin, inv_cell, dims)


@numba.njit(cache=True, nogil=True)
def _grow(P, PAR, NXT, HEAD, N, origin, inv_cell, cell, dims, boundary, tree, step, goal_bias,
          uniforms, state, explore, max_work):
    """Consume ``uniforms`` (count, 4) from ``state[1]``: columns 0-2 become a sample in the
    boundary, column 3 decides the goal bias. ``state``: [active tree, cursor, join a, join b,
    checks, connecting, connect target, connect vertex, work] (see ``_connect``); work counts
    the vertices and hash cells looked at plus WORK_PER_CHECK per segment check.

    Returns _FOUND when the trees join (state[2], state[3] are the joined vertices of trees
    0 and 1), _OUT_OF_SAMPLES, _FULL when a tree needs more room, or _PAUSED once the work
    reaches ``max_work``; a call after _FULL or _PAUSED resumes exactly where it stopped.
    """
    cap = P.shape[1]
    q_new = np.empty(3)
    sample = np.empty(3)
    if state[5]:
        code = _connect(P, PAR, NXT, HEAD, N, origin, inv_cell, cell, dims, boundary, tree, step, state,
                        max_work)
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
        near = _nearest(a, q, P, NXT, HEAD, N, origin, inv_cell, cell, dims, state)
        _steer(P[a, near], q, step, q_new)
        state[0] = b
        pa = P[a, near]
        if q_new[0] == pa[0] and q_new[1] == pa[1] and q_new[2] == pa[2]:
            continue
        state[4] += 1
        state[8] += WORK_PER_CHECK
        if not segment_free_kernel(boundary, tree, pa[0], pa[1], pa[2], q_new[0], q_new[1], q_new[2]):
            continue
        new = _insert(a, q_new[0], q_new[1], q_new[2], near, P, PAR, NXT, HEAD, N, origin, inv_cell, dims)
        if explore:
            continue
        state[5] = 1
        state[6] = new
        state[7] = _nearest(b, P[a, new], P, NXT, HEAD, N, origin, inv_cell, cell, dims, state)
        state[1] = s + 1
        code = _connect(P, PAR, NXT, HEAD, N, origin, inv_cell, cell, dims, boundary, tree, step, state,
                        max_work)
        if code != 0:
            return code
    state[1] = uniforms.shape[0]
    return _OUT_OF_SAMPLES


@numba.njit(cache=True, nogil=True)
def _k_nearest(u, pts, k, radius, shells, lo, inv, cell, dims, cell_start, members, best_v, best_d):
    """The up to ``k`` vertices nearest to vertex u within ``radius`` among the cells at most
    ``shells`` cells away (into best_v / best_d, squared distances, nearest first); returns
    how many. Stops early once every vertex not yet seen is farther than the k-th found.

    Approximate on purpose: the cells hold about k/8 vertices each, so the 27 around u usually
    hold the true k nearest, and searching further out (as the exact search did) cost the
    tower re-route 35 % more time for the same paths."""
    pu = pts[u]
    r2 = radius * radius
    found = 0
    ci, cj, cq = _cell(pu, lo, inv, dims)
    for r in range(min(max(dims[0], dims[1], dims[2]), shells) + 1):
        for i in range(max(ci - r, 0), min(ci + r, dims[0] - 1) + 1):
            for j in range(max(cj - r, 0), min(cj + r, dims[1] - 1) + 1):
                edge_ij = abs(i - ci) == r or abs(j - cj) == r
                for q in range(max(cq - r, 0), min(cq + r, dims[2] - 1) + 1):
                    if not edge_ij and abs(q - cq) != r:
                        continue  # inside the shell: seen in an earlier one
                    c = (i * dims[1] + j) * dims[2] + q
                    for m in range(cell_start[c], cell_start[c + 1]):
                        v = members[m]
                        d2 = (pts[v, 0] - pu[0]) ** 2 + (pts[v, 1] - pu[1]) ** 2 + (pts[v, 2] - pu[2]) ** 2
                        if v == u or d2 > r2 or (found == k and d2 >= best_d[k - 1]):
                            continue
                        slot = found
                        while slot > 0 and best_d[slot - 1] > d2:
                            slot -= 1
                        for s in range(min(found, k - 1), slot, -1):
                            best_v[s], best_d[s] = best_v[s - 1], best_d[s - 1]
                        best_v[slot], best_d[slot] = v, d2
                        found = min(found + 1, k)
        reach = r * cell
        if reach >= radius or (found == k and best_d[k - 1] <= reach * reach):
            break
    return found


@numba.njit(cache=True, nogil=True)
def _roadmap_route(pts, par, start, goal, join_a, join_b, boundary, tree, radius, k, shells, max_cells):
    """Shortest start-goal route through both trees plus free short links between vertices.

    ``pts`` (n, 3): both trees' vertices; ``par``: tree parents (-1 at the roots);
    ``join_a`` / ``join_b``: the two vertices (one per tree, the same point) where the trees met.
    The roadmap: tree edges, the join, and links from each vertex to its ``k`` nearest vertices
    within ``radius`` metres (among the cells up to ``shells`` away: see ``_k_nearest``),
    searched with A*; a link is checked only when it would improve its end's cost, so only a
    small part of the roadmap is ever checked. Returns (vertex indices start..goal, checks);
    empty when the goal is unreachable.
    """
    n = pts.shape[0]
    child_start, children = _group_by(par, n)
    # vertices hashed into cells of about k/8 vertices each if they filled the boundary evenly,
    # never above the radius
    lo = boundary[:3].copy()
    volume = 1.0
    for d in range(3):
        volume *= max(boundary[d + 3] - boundary[d], 1e-9)
    cell, dims = _hash_grid(boundary, min(max(0.5 * (volume * k / n) ** (1.0 / 3.0), radius / 16.0), radius),
                            max_cells)
    inv = 1.0 / cell
    cell_of = np.empty(n, dtype=np.int64)
    for v in range(n):
        cell_of[v] = _cell_index(pts[v], lo, inv, dims)
    cell_start, members = _group_by(cell_of, dims[0] * dims[1] * dims[2])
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
        # tree edges (free by construction) and the join
        for e in range(child_start[u], child_start[u + 1] + 2):
            if e < child_start[u + 1]:
                v = children[e]
            elif e == child_start[u + 1]:
                v = par[u]
            else:
                v = join_b if u == join_a else (join_a if u == join_b else -1)
            if v < 0 or heap_pos[v] == CLOSED:
                continue
            gv = g[u] + point_distance(pu, pts[v])
            if heap_pos[v] == 0 or gv < g[v]:
                g[v] = gv
                pred[v] = u
                size = heap_push(heap_node, heap_key, heap_pos, size, v, gv + point_distance(pts[v], gp))
        # links, checked only when they would improve a vertex's cost
        for s in range(_k_nearest(u, pts, k, radius, shells, lo, inv, cell, dims, cell_start, members, best_v, best_d)):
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
    cell, dims = _hash_grid(boundary, step / cells_per_step, max_cells)
    P = np.empty((2, capacity, 3))
    PAR = np.empty((2, capacity), dtype=np.int64)
    NXT = np.empty((2, capacity), dtype=np.int64)
    HEAD = np.full((2, dims[0] * dims[1] * dims[2]), -1, dtype=np.int64)
    N = np.zeros(2, dtype=np.int64)
    origin = boundary[:3].copy()
    inv_cell = 1.0 / cell
    _insert(0, start[0], start[1], start[2], -1, P, PAR, NXT, HEAD, N, origin, inv_cell, dims)
    _insert(1, goal[0], goal[1], goal[2], -1, P, PAR, NXT, HEAD, N, origin, inv_cell, dims)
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

    def branch(self, t: int, v: int) -> np.ndarray:
        """Vertices from v of tree t up to its root."""
        return _branch(self.P[t], self.PAR[t], v)


class BiRRT(Planner):
    """RRT-Connect planner; ``solve(problem, checker=None, rng=...)`` returns a ``Result``.

    ``checker`` (default: the problem's boxes inflated by its clearance) must expose
    ``boundary`` and ``boxes``, which the compiled loop tests exactly, and ``segments_free``.
    """

    name = "birrt"
    reported = {"step": "step_m", "goal_bias": "goal_bias"}

    def __init__(self, params: BiRRTParams = BiRRTParams()):
        super().__init__(params)

    def preflight(self, problem: Problem) -> None:
        """Refuse a boundary so large that squared distances between samples would overflow."""
        extent = float(np.max(np.asarray(problem.map.boundary[3:], float) - problem.map.boundary[:3]))
        if not extent <= MAX_EXTENT_M:
            raise ResourceLimit(f"the boundary is {extent:.3g} m across: too large for Bi-RRT's distance "
                                f"arithmetic (limit {MAX_EXTENT_M:g} m)")

    def search(self, problem: Problem, checker, rng: np.random.Generator, deadline: Deadline) -> Result:
        p = self.params
        boundary, tree = checker_arrays(checker)
        stats = {"expansions": 0, "nodes": 2, "collision_checks": 0, "iterations": 0}
        self.preflight(problem)
        checks0 = checker.checks
        if checker.segment_free(problem.start, problem.goal):
            stats["collision_checks"] = 1
            return Result(Status.SOLVED, np.array([problem.start, problem.goal]), stats=stats)
        trees = _Trees(problem.start, problem.goal, boundary, p.step_m)
        state = np.zeros(9, dtype=np.int64)

        def run(iterations: int, explore: bool) -> tuple[int, int]:
            done = 0
            while done < iterations:
                if deadline.expired():
                    return _OUT_OF_SAMPLES, done
                count = min(p.batch, iterations - done)
                uniforms = rng.random((count, 4))
                state[1] = 0
                while True:
                    budget = int(state[8]) + WORK_PER_CALL
                    code = _grow(trees.P, trees.PAR, trees.NXT, trees.HEAD, trees.N, trees.origin,
                                 trees.inv_cell, trees.cell, trees.dims, boundary, tree, p.step_m,
                                 p.goal_bias, uniforms, state, explore, budget)
                    if code == _FULL:
                        if 2 * trees.capacity > p.max_vertices_per_tree:
                            log.info("Bi-RRT: a tree holds %d vertices (limit %d); giving up",
                                     trees.capacity, p.max_vertices_per_tree)
                            stats["tree_full"] = True
                            return _OUT_OF_SAMPLES, done
                        trees.grow_capacity()
                    elif code == _PAUSED:
                        if deadline.expired():
                            return _OUT_OF_SAMPLES, done
                    else:
                        break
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
                stats["tree_path_length"] = path_length(path)
                if p.explore_factor > 0:
                    extra = int(min(max(p.explore_factor * used, p.explore_min), p.max_iterations - used))
                    _, stats["explore_iterations"] = run(extra, explore=True)
                # the re-route runs in one compiled call: start it only if it fits in the limit
                stats["rerouted"] = deadline.remaining() > ROUTE_SECONDS_PER_VERTEX * float(trees.N.sum())
                if stats["rerouted"]:
                    path = self._roadmap_path(trees, path, (int(state[2]), int(state[3])), checker, boundary, tree)
                else:
                    log.info("Bi-RRT: no time left to re-route %d vertices; keeping the trees' path",
                             int(trees.N.sum()))
        stats["nodes"] = int(trees.N.sum())
        checker.checks += int(state[4])
        stats["collision_checks"] = checker.checks - checks0
        if status is not Status.SOLVED:
            return Result(status, stats=stats)
        path[0], path[-1] = problem.start, problem.goal
        return Result(Status.SOLVED, path, stats=stats)

    def _roadmap_path(self, trees: _Trees, tree_path: np.ndarray, join: tuple[int, int], checker,
                      boundary: np.ndarray, tree: BoxTree) -> np.ndarray:
        """The shortest start-goal route through both trees used as a roadmap (``_roadmap_route``).

        ``join``: the vertices of tree 0 and tree 1 where the trees met (the same point).
        """
        n0 = int(trees.N[0])
        pts, par = _stack_trees(trees.P, trees.PAR, trees.N)
        route, checks = _roadmap_route(pts, par, 0, n0, join[0], n0 + join[1], boundary, tree,
                                       float(self.params.roadmap_radius_m), int(self.params.roadmap_neighbors),
                                       KNN_SHELLS, MAX_HASH_CELLS)
        checker.checks += int(checks)
        if not len(route):
            return tree_path
        return pts[route].copy()
