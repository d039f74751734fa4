"""Weighted A* on 26-connected lattices with exact edge checks, coarse to fine.

Corrections to the ECE276B course report this project started from (its section III.B): a move by
d in {-1,0,1}^3 costs its true length r*|d| (r, sqrt2 r, sqrt3 r), so the heuristic is consistent
and cost <= w * optimal; every traversed edge r*k -> r*k' is itself checked against the closed
(inflated) boxes; and start and goal join the lattice through checked segments, so the path
begins exactly at the start and ends exactly at the goal.

Coarse to fine (``AStarParams.coarse_factor``): the search runs first on a lattice
``coarse_factor`` times coarser than ``resolution_m``, with a plane through the middle of every
opening between facing boxes (or a box and the boundary) narrower than that spacing
(``gap_lattice``), then, only if that lattice holds no route, on lattices twice as fine, down to
the even lattice at ``resolution_m`` itself, which decides. So the planner reports ``no_path``
only when the single-resolution search at ``resolution_m`` does too (it is resolution-complete
at ``resolution_m``; the gap planes may also pass an opening narrower than ``resolution_m``
between facing faces, which that search cannot), and finds a route in a few thousand expansions where that search needs
hundreds of thousands. Why this rather than a multi-resolution lattice or HPA*: after
smoothing (``planners.smoothing``) the lattice's spacing barely changes the length (the
bundled maps' lengths at 0.4 m and 0.1 m agree within 0.1 %); what the fine lattice buys is
that no opening it could pass is missed, and the fallback keeps exactly that, while the gap
planes let the coarse lattice through the narrow openings of facing box faces. Why no fine
pass in a corridor round the coarse route: the corridor holds routes of the coarse route's
own homotopy class, which smoothing already shortens to the same length.

Any-angle on the coarse lattices (``AStarParams.any_angle``, Lazy Theta*, Nash et al. 2010): a
node reached from u takes u's parent as its own, at the straight-line cost from there, and on
expansion keeps it only if the segment from it is free (else the cheapest expanded neighbour by
a checked edge). Why: the taut stage can move bends but not change the way round, and the
lattice metric, up to 8 % over the straight line off the 26 directions, ranks ways round by
lattice lengths, not by their taut ones. The finest even lattice, which decides ``no_path``,
keeps the lattice metric. The weight's bound is on the lattice metric searches (the finest
lattice, or ``any_angle`` off): the path's lattice cost is <= w times the optimum of the lattice
that produced it (``stats.extra["lattice_spacing_m"]``, uneven when ``lattice_planes`` > 0); an
any-angle search has none (Lazy Theta* is not optimal either). What the coarse lattice
can miss is an opening narrower than its spacing that is not between facing faces (a gap
between box corners): a route through one is then found only when no coarser route exists.

Heuristic: on an even lattice searched by the lattice metric the lattice norm (the shortest
26-connected move sequence's length, ignoring boxes), far tighter than the Euclidean distance
for the 26 directions; on an uneven one, or any-angle, the Euclidean distance.

Why numba: a grid search is a tight loop of heap operations and neighbour relaxations that
numpy cannot vectorise. Compiling it keeps every array indexed by cell (no dicts of tuples),
about 28 bytes a cell (up to 36 on an any-angle lattice), and makes it as fast as a compiled Dijkstra (scikit-image's
MCP_Geometric) on the same grid. Edges are checked lazily: a cell that no box touches is free
for every edge inside it (one byte lookup); only cells that a box touches run the exact slab
test, through the checker's box tree (``planners.collision.BoxTree``).
"""
from __future__ import annotations

import logging
import math
from collections import namedtuple
from dataclasses import dataclass

import numba
import numpy as np

from planners.collision import checker_arrays, segment_free_kernel
from planners.geometry.boxtree import tree_hits
from planners.geometry.lattice import Lattice, build_lattice, edge_lattice, face_orders_of, gap_lattice, grid_cells
from planners.heap import CLOSED, heap_pop, heap_push
from planners.params import cli
from planners.pipeline import Planner
from planners.problem import Deadline, InvalidProblem, Problem, ResourceLimit, Result, Stats, Status, check_number
from planners.smoothing import QUICK_SMOOTHING, SmoothingParams

log = logging.getLogger(__name__)

BYTES_PER_CELL = 28  # g 8, heap key 8, heap node 4, heap position 4, parent, blocked, dirty and goal flag 1 each
# (an any-angle search, on the coarse lattices only, adds its parent node and, from PREFIX_SUM_BOXES
# boxes on, a prefix sum, 4 each)
MAX_WEIGHT = 1e6   # beyond this, f = g + w*h orders nodes by h alone: greedy search already
START_PARENT = 26  # parent code of lattice nodes joined to the start (0-25 are the 26 move directions)
_SEARCHING, _FOUND, _EXHAUSTED = 0, 1, 2
SQRT2_1 = math.sqrt(2.0) - 1.0
SQRT3_2 = math.sqrt(3.0) - math.sqrt(2.0)
# of h added to a key: among equal f, the node nearer the goal first (so the cost bound is
# (w + 1e-9) x optimal)
TIE_BREAK = 1e-9

# The compiled search takes its arrays in named bundles, so two cannot be swapped unnoticed.
# numba compiles the field access away: the call costs the same as with flat arguments.
GridArrays = namedtuple("GridArrays", "xs ys zs ny nz blocked dirty")  # padded axes (m), flat uint8 flags
# per direction: node step, cell step, length (m; empty on an uneven lattice), (dx, dy, dz)
Moves = namedtuple("Moves", "offset cell_offset step_len dirs")
# g in m; see _search for state. Any-angle search only (else empty): ``via`` each node's parent
# node (-1: the start point), ``dirty_sum`` the dirty cells' 3-D prefix sums (see ``_clean_between``)
OpenSet = namedtuple("OpenSet", "g parent heap_node heap_key heap_pos state via dirty_sum")
# goal (m), lattice nodes that see it, their costs (m), and how much the lattice norm may
# overstate a goal link's length (m; see ``_slack``)
GoalLinks = namedtuple("GoalLinks", "point flag nodes costs slack")


MAX_COARSE_FACTOR = 64
PREFIX_SUM_BOXES = 64   # an any-angle search sums the dirty cells (``_dirty_sums``) from this many boxes on


@dataclass(frozen=True)
class AStarParams:
    """``weight`` w >= 1 of f = g + w*h; ``resolution_m`` the finest lattice's spacing in
    metres (the one the planner is complete at); ``coarse_factor`` the first lattice's spacing
    as a multiple of it (a power of two; each further lattice halves it; 1 = the even lattice
    at ``resolution_m`` alone); ``max_grid_bytes`` refuse grids whose search arrays would
    exceed this; ``expansions_per_slice`` how often (in expansions) the time limit is checked;
    ``smoothing``: the quick preset, as Bi-RRT's (the taut stage after it does the rest: the
    thorough one gave the same lengths on every bundled and held-out map for 1.1-2.5 x the time);
    ``alternative_points``: when the first (coarse) lattice has at most this many points, a
    second one shifted by a quarter spacing is searched too and its route handed to the
    pipeline as an alternative (the taut stage tightens both; the shorter wins; 0 = never);
    ``edge_points``: then also the any-angle route on a lattice of twice that spacing with a
    plane beside every box face (``edge_route``), when it has at most this many points (0 = never);
    ``any_angle``: the coarse lattices (all but the finest, which decides ``no_path``) are
    searched any-angle (Lazy Theta*, see ``_settle``): a node's parent is any expanded node it
    sees, so a route costs nearly its straight-line length, not its lattice length (the lattice
    metric overstates diagonal-ish legs by up to 8 %, and so may prefer a way round whose taut
    path is up to 2 % longer: measured in forests of pillars). The shifted alternative keeps the
    lattice metric: a second opinion of another kind."""

    weight: float = cli(1.0, "weight", "A* heuristic weight w >= 1 of f = g + w h (default 1)")
    resolution_m: float = cli(0.1, "resolution", "A* lattice spacing in m: the finest, at which it is complete "
                                                 "(default 0.1)")
    coarse_factor: int = 4
    max_grid_bytes: float = 4e9
    expansions_per_slice: int = 200_000
    alternative_points: int = cli(20_000, "alternative-points",
                                  "A*: search other ways round (the first lattice shifted, an edge lattice) "
                                  "when the first lattice has at most this many points; 0 = never: faster on "
                                  "small maps, measured up to 1.07 x as long on generated worlds (default 20000)",
                                  kind="count")
    edge_points: int = cli(250_000, "edge-points", "A*: the edge lattice's way round only when it has at most "
                                                   "this many points; 0 = never (default 250000)", kind="count")
    any_angle: bool = True
    smoothing: SmoothingParams = QUICK_SMOOTHING

    def __post_init__(self) -> None:
        check_number(self.weight, "weight", minimum=1, maximum=MAX_WEIGHT)
        check_number(self.resolution_m, "resolution", "m", above=0)
        check_number(self.coarse_factor, "coarse factor", minimum=1, maximum=MAX_COARSE_FACTOR, integer=True)
        if self.coarse_factor & (self.coarse_factor - 1):
            raise InvalidProblem(f"coarse factor must be a power of two, got {self.coarse_factor}")
        check_number(self.max_grid_bytes, "max grid bytes", above=0)
        check_number(self.expansions_per_slice, "expansions per slice", minimum=1, integer=True)
        check_number(self.alternative_points, "alternative points", minimum=0, integer=True)
        check_number(self.edge_points, "edge points", minimum=0, integer=True)


# the 26 moves (dx, dy, dz), their lengths on a lattice of spacing 1, and the corner of the cell
# each move crosses (relative to its start point)
DIRS = np.array([(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
                 if (dx, dy, dz) != (0, 0, 0)], dtype=np.int64)
UNIT_LENGTHS = np.linalg.norm(DIRS, axis=1)
_CELL_CORNERS = np.minimum(DIRS, 0)


def _offsets(shape) -> tuple[np.ndarray, np.ndarray]:
    """Per move, the flat index step of a node and of the cell the move crosses."""
    strides = np.array([shape[1] * shape[2], shape[2], 1], dtype=np.int64)
    return DIRS @ strides, _CELL_CORNERS @ strides


# ----------------------------------------------------------------------------------------
# compiled search


@numba.njit(cache=True, nogil=True)
def lattice_norm(dx, dy, dz):
    """The length (m) of the shortest 26-connected move sequence with displacement (dx, dy, dz) on
    an even lattice, ignoring the lattice's spacing: a norm, at least the Euclidean one."""
    a, b, c = abs(dx), abs(dy), abs(dz)
    if a < b:
        a, b = b, a
    if b < c:
        b, c = c, b
        if a < b:
            a, b = b, a
    return a + SQRT2_1 * b + SQRT3_2 * c


@numba.njit(cache=True, nogil=True)
def _heuristic(dx, dy, dz, uniform, slack):
    """A lower bound (m) on the cost to the goal from a node displaced (dx, dy, dz) from it.

    Even lattice: the lattice norm less ``slack`` (what it may overstate the goal links by),
    but never below the Euclidean distance; both bounds are consistent, so their maximum is.
    Uneven lattice: the Euclidean distance."""
    e = math.sqrt(dx * dx + dy * dy + dz * dz)
    if not uniform:
        return e
    return max(lattice_norm(dx, dy, dz) - slack, e)


@numba.njit(cache=True, nogil=True)
def _search(budget, weight, grid, moves, open_set, goal_links, tree, start):
    """Run up to ``budget`` expansions. ``open_set.state``: [heap size, expansions, checks, best
    goal node].

    Node ``len(blocked)`` is the virtual goal; it is reached from the lattice nodes in
    ``goal_links.nodes`` at the extra cost ``goal_links.costs``.
    """
    xs, ys, zs, ny, nz, blocked, dirty = grid
    offset, cell_offset, step_len, dirs = moves
    g, parent, heap_node, heap_key, heap_pos, state, via, _sum = open_set
    goal, goal_flag, goal_nodes, goal_costs, slack = goal_links
    any_angle = via.shape[0] > 0
    size = state[0]
    expansions = state[1]
    checks = state[2]
    goal_node = blocked.shape[0]
    gx, gy, gz = goal[0], goal[1], goal[2]
    uniform = step_len.shape[0] > 0
    p, px, py, pz, gp = -1, 0.0, 0.0, 0.0, 0.0   # any-angle: the parent offered to u's neighbours
    result = 0
    for _ in range(budget):
        if size == 0:
            result = 2
            break
        u, size = heap_pop(heap_node, heap_key, heap_pos, size)
        if u == goal_node:
            result = 1
            break
        expansions += 1
        ui, uj, uk = _split(u, ny, nz)
        xu, yu, zu = xs[ui], ys[uj], zs[uk]
        if any_angle:
            checks += _settle(u, ui, uj, uk, grid, moves, open_set, start, tree)
            if g[u] == np.inf:   # no free way in after all (cannot happen: the edge that reached u was checked)
                continue
            p = via[u]   # u's neighbours are offered u's parent
            px, py, pz = _point(p, xs, ys, zs, ny, nz, start)
            gp = 0.0 if p < 0 else g[p]
        gu = g[u]
        if goal_flag[u]:
            for q in range(goal_nodes.shape[0]):
                if goal_nodes[q] == u:
                    cand = gu + goal_costs[q]
                    if heap_pos[goal_node] == 0 or cand < g[goal_node]:
                        g[goal_node] = cand
                        state[3] = u
                        size = heap_push(heap_node, heap_key, heap_pos, size, goal_node, cand)
        for d in range(26):
            v = u + offset[d]
            if blocked[v] or heap_pos[v] == CLOSED:
                continue
            xv, yv, zv = xs[ui + dirs[d, 0]], ys[uj + dirs[d, 1]], zs[uk + dirs[d, 2]]
            if any_angle:   # through u's parent; whether it sees v is settled when v is expanded
                ng = gp + math.sqrt((xv - px) ** 2 + (yv - py) ** 2 + (zv - pz) ** 2)
            elif uniform:
                ng = gu + step_len[d]
            else:   # an uneven lattice: the edge's own length
                ng = gu + math.sqrt((xv - xu) ** 2 + (yv - yu) ** 2 + (zv - zu) ** 2)
            if heap_pos[v] != 0 and ng >= g[v]:
                continue
            if dirty[u + cell_offset[d]]:
                checks += 1
                if tree_hits(tree, xu, yu, zu, xv, yv, zv):
                    continue
            g[v] = ng
            if any_angle:
                via[v] = p
            else:
                parent[v] = d
            h = _heuristic(xv - gx, yv - gy, zv - gz, uniform and not any_angle, slack)
            size = heap_push(heap_node, heap_key, heap_pos, size, v, ng + (weight + TIE_BREAK) * h)
    state[0] = size
    state[1] = expansions
    state[2] = checks
    return result


@numba.njit(cache=True, nogil=True, inline="always")
def _split(node, ny, nz):
    """The (i, j, k) lattice indices of flat node index ``node`` (a hot path: inlined)."""
    return node // (ny * nz), (node // nz) % ny, node % nz


@numba.njit(cache=True, nogil=True)
def _point(node, xs, ys, zs, ny, nz, start):
    """The coordinates (m) of a lattice node, or of the start point for -1."""
    if node < 0:
        return start[0], start[1], start[2]
    i, j, k = _split(node, ny, nz)
    return xs[i], ys[j], zs[k]


@numba.njit(cache=True, nogil=True)
def _dirty_sums(dirty, shape):
    """Flat (nx+1, ny+1, nz+1) prefix sums of the flat dirty-cell flags: entry (i, j, k) counts
    the dirty cells with all three indices below (i, j, k)."""
    nx, ny, nz = shape
    out = np.zeros((nx + 1) * (ny + 1) * (nz + 1), dtype=np.int32)
    sy, sx = nz + 1, (ny + 1) * (nz + 1)
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                q = (i + 1) * sx + (j + 1) * sy + k + 1
                out[q] = (dirty[(i * ny + j) * nz + k] + out[q - sx] + out[q - sy] + out[q - 1]
                          - out[q - sx - sy] - out[q - sx - 1] - out[q - sy - 1] + out[q - sx - sy - 1])
    return out


@numba.njit(cache=True, nogil=True)
def _clean_between(sums, ny, nz, pi, pj, pk, ui, uj, uk):
    """Whether no box touches the closed cells spanning the lattice points (pi, pj, pk) and
    (ui, uj, uk): then the segment between them, inside those cells, is free with no exact test.
    Cell c spans points c..c+1 and is dirty when any box touches it closed, so a segment in
    the plane of points c is covered by cell c alone."""
    i0, i1 = min(pi, ui), max(max(pi, ui), min(pi, ui) + 1)
    j0, j1 = min(pj, uj), max(max(pj, uj), min(pj, uj) + 1)
    k0, k1 = min(pk, uk), max(max(pk, uk), min(pk, uk) + 1)
    sy, sx = nz + 1, (ny + 1) * (nz + 1)
    count = (sums[i1 * sx + j1 * sy + k1] - sums[i0 * sx + j1 * sy + k1] - sums[i1 * sx + j0 * sy + k1]
             - sums[i1 * sx + j1 * sy + k0] + sums[i0 * sx + j0 * sy + k1] + sums[i0 * sx + j1 * sy + k0]
             + sums[i1 * sx + j0 * sy + k0] - sums[i0 * sx + j0 * sy + k0])
    return count == 0


@numba.njit(cache=True, nogil=True)
def _settle(u, ui, uj, uk, grid, moves, open_set, start, tree):
    """Any-angle search, on expanding ``u``: keep its parent if the segment from it is free, else
    take the expanded neighbour (by a checked lattice edge) that reaches ``u`` cheapest (Lazy
    Theta*'s vertex update). Returns the segments tested."""
    xs, ys, zs, ny, nz, blocked, dirty = grid
    g, via, heap_pos = open_set.g, open_set.via, open_set.heap_pos
    xu, yu, zu = xs[ui], ys[uj], zs[uk]
    p = via[u]
    if p >= 0 and open_set.dirty_sum.shape[0] and _clean_between(open_set.dirty_sum, ny, nz, *_split(p, ny, nz),
                                                                 ui, uj, uk):
        return 0
    px, py, pz = _point(p, xs, ys, zs, ny, nz, start)
    if not tree_hits(tree, px, py, pz, xu, yu, zu):
        return 1
    tested = 1
    best = np.inf
    for d in range(26):
        v = u + moves.offset[d]
        if blocked[v] or heap_pos[v] != CLOSED:
            continue
        xv, yv, zv = xs[ui + moves.dirs[d, 0]], ys[uj + moves.dirs[d, 1]], zs[uk + moves.dirs[d, 2]]
        cand = g[v] + math.sqrt((xv - xu) ** 2 + (yv - yu) ** 2 + (zv - zu) ** 2)
        if cand >= best:
            continue
        if dirty[u + moves.cell_offset[d]]:
            tested += 1
            if tree_hits(tree, xu, yu, zu, xv, yv, zv):
                continue
        best = cand
        via[u] = v
    g[u] = best
    return tested


# ----------------------------------------------------------------------------------------
# planner


class AStar(Planner):
    """Weighted A*, coarse to fine (see the module docstring); the lattice is built from the
    checker's ``boundary`` and ``boxes``."""

    name = "astar"
    reported = {"weight": "weight", "resolution": "resolution_m", "alternative_points": "alternative_points",
                "edge_points": "edge_points"}
    Params = AStarParams

    def preflight(self, problem: Problem) -> None:
        """Raise ResourceLimit if the grid for ``problem`` would not fit, before anything is allocated."""
        p = self.params
        cells = grid_cells(np.asarray(problem.map.boundary, float), p.resolution_m)
        need = cells * BYTES_PER_CELL
        if not need <= p.max_grid_bytes or cells >= 2**31 - 2:  # node indices are int32
            size = f"{cells:.3g} cells" if math.isfinite(cells) else "more cells than a float can count"
            raise ResourceLimit(
                f"a {p.resolution_m:g} m grid over this map has {size} and needs about "
                f"{need / 1e9:.3g} GB (limit {p.max_grid_bytes / 1e9:.1f} GB); use a coarser --resolution")

    def search(self, problem: Problem, checker, rng, deadline: Deadline) -> Result:
        """The grid search alone, coarse to fine: returns the raw (unsmoothed) path of the first
        lattice that holds one (see the module docstring). ``rng`` is unused.

        ``stats.extra``: ``level_spacings_m`` and ``level_expansions`` (one entry per lattice
        searched, coarsest first), and for the lattice that gave the path ``lattice_spacing_m``
        and ``lattice_planes`` (planes through narrow openings; 0 = an even lattice)."""
        p = self.params
        start, goal = problem.start, problem.goal
        stats = Stats()
        self.preflight(problem)
        if checker.segment_free(start, goal):
            stats.collision_checks = 1
            return Result(Status.SOLVED, np.array([start, goal]), stats=stats)
        boundary, _ = checker_arrays(checker)
        orders = face_orders_of(checker)
        spacings, expansions = [], []
        stats.extra.update(level_spacings_m=spacings, level_expansions=expansions)
        factor = int(p.coarse_factor)
        while True:
            r = p.resolution_m * factor
            if factor > 1:
                lat, planes = gap_lattice(boundary, checker.boxes, r, deadline, orders)
            else:   # the finest lattice is the even one at the resolution: it decides
                lat, planes = build_lattice(boundary, checker.boxes, r, deadline), 0
            if lat is None or deadline.expired():
                stats.extra["message"] = (f"the {problem.time_limit_s:g} s time limit ran out building the {r:g} m "
                                          "lattice")
                return Result(Status.TIMEOUT, stats=stats)
            level = Stats()
            res = self.search_lattice(problem, checker, lat, deadline, level, r if planes == 0 else None,
                                      p.any_angle and factor > 1)
            spacings.append(r)
            expansions.append(level.expansions)
            stats.expansions += level.expansions
            stats.nodes += level.nodes
            stats.collision_checks += level.collision_checks
            if res.status is not Status.NO_PATH or factor == 1:
                break
            log.info("astar: no route on the %.3g m lattice; trying %.3g m", r, r / 2)
            factor //= 2
        blocked_end = res.stats.extra.pop("blocked_end", None)
        stats.extra.update(res.stats.extra, lattice_spacing_m=r, lattice_planes=planes)
        if res.status is Status.NO_PATH:
            why = blocked_end or (f"searched all {level.expansions} lattice points reachable from the start without "
                                  "reaching the goal")
            stats.extra["message"] = (f"{why} ({r:g} m lattice, the finest; {problem.clearance:g} m clearance): "
                                      "no path at this resolution; a finer one may pass a narrower opening")
        elif res.status is Status.TIMEOUT:
            stats.extra["message"] = (f"the {problem.time_limit_s:g} s time limit ran out searching the {r:g} m "
                                      f"lattice after {stats.expansions} expansions")
        alternatives = []
        if (res.ok and factor > 1 and lat.blocked.size <= p.alternative_points and p.smoothing.enabled
                and p.smoothing.taut and not deadline.expired()):
            alternatives = self._shifted(problem, checker, boundary, r, orders, deadline, stats)
            alternatives += self.edge_route(problem, checker, 2 * r, deadline, stats)
        return Result(res.status, res.path, stats=stats, alternatives=alternatives)

    def _shifted(self, problem: Problem, checker, boundary, r: float, orders, deadline: Deadline, stats: Stats) -> list:
        """The route on the lattice of spacing ``r`` shifted by a quarter spacing, as a list of at
        most one alternative path. Why: a coarse lattice may prefer a corridor whose taut path is
        longer than its neighbour's (measured: 1.2 % in a forest of pillars); another lattice
        often sees the other one, for the cost of one more coarse search."""
        shifted = boundary.copy()
        shifted[:3] += r / 2   # the points stay centred in [lo + r/2, hi]: a quarter spacing over
        lat, planes = gap_lattice(shifted, checker.boxes, r, deadline, orders)
        if lat is None:
            return []
        return self._alternative(problem, checker, lat, r if planes == 0 else None, False, deadline, stats,
                                 "alternative_expansions")

    def edge_route(self, problem: Problem, checker, spacing_m: float, deadline: Deadline, stats: Stats) -> list:
        """The any-angle route on the edge lattice at ``spacing_m`` (``planners.geometry.lattice.edge_lattice``:
        a plane beside every box face) as a list of at most one alternative path; none when that
        lattice has more than ``edge_points`` points. Why: the coarse lattices' points lie up to
        half a spacing off the box edges, so which of two ways round within about 1 % is the
        shorter is the lattices' luck (measured: 3 of 60 held-out forests and 2 of 60 bug traps
        went the longer way); beside the edges the route's cost is close to its taut length."""
        if self.params.edge_points <= 0 or deadline.expired():
            return []
        boundary, _ = checker_arrays(checker)
        lat = edge_lattice(boundary, checker.boxes, spacing_m, self.params.edge_points, deadline,
                           face_orders_of(checker))
        if lat is None:
            return []
        return self._alternative(problem, checker, lat, None, True, deadline, stats, "edge_expansions")

    def _alternative(self, problem: Problem, checker, lat: Lattice, spacing_m: float | None, any_angle: bool,
                     deadline: Deadline, stats: Stats, key: str) -> list:
        """The route on ``lat`` as a list of at most one alternative path, its search counted in
        ``stats`` (its expansions also under ``stats.extra[key]``)."""
        level = Stats()
        res = self.search_lattice(problem, checker, lat, deadline, level, spacing_m, any_angle)
        stats.extra[key] = level.expansions
        stats.expansions += level.expansions
        stats.nodes += level.nodes
        stats.collision_checks += level.collision_checks
        return [res.path] if res.ok else []

    def search_lattice(self, problem: Problem, checker, lat: Lattice, deadline: Deadline, stats: Stats,
                       spacing_m: float | None, any_angle: bool = False) -> Result:
        """The search on a lattice built by ``build_lattice`` at even ``spacing_m`` (None: an
        uneven lattice, each edge costing its own length): the raw path start..goal (no
        straight-line shortcut, no size check: ``search`` does those)."""
        p = self.params
        start, goal = problem.start, problem.goal
        boundary, tree = checker_arrays(checker)
        xs, ys, zs = lat.axes
        ny, nz = lat.shape[1], lat.shape[2]
        n = lat.blocked.shape[0]
        stats.nodes = int(n - lat.blocked.sum())
        offset, cell_offset = _offsets(lat.shape)
        uniform = spacing_m is not None
        step_len = UNIT_LENGTHS * spacing_m if uniform else np.zeros(0)
        g = np.empty(n + 1)                            # valid where heap_pos != 0
        parent = np.empty(n, dtype=np.int8)            # valid where heap_pos != 0
        heap_node = np.empty(n + 1, dtype=np.int32)
        heap_key = np.empty(n + 1, dtype=np.float64)
        heap_pos = np.zeros(n + 1, dtype=np.int32)
        state = np.array([0, 0, 0, -1], dtype=np.int64)
        start_nodes, start_costs, tested_start = _links(start, xs, ys, zs, lat.blocked, ny, nz, boundary, tree)
        goal_nodes, goal_costs, tested_goal = _links(goal, xs, ys, zs, lat.blocked, ny, nz, boundary, tree)
        checker.checks += tested_start + tested_goal
        stats.collision_checks += tested_start + tested_goal
        if not len(start_nodes) or not len(goal_nodes):
            which = "start" if not len(start_nodes) else "goal"
            log.info("astar: no lattice point visible from the %s", which)
            stats.extra["blocked_end"] = f"no lattice point is visible from the {which}"
            return Result(Status.NO_PATH, stats=stats)
        goal_flag = np.zeros(n, dtype=np.uint8)
        goal_flag[goal_nodes] = 1
        slack = _slack(goal_nodes, xs, ys, zs, ny, nz, goal) if uniform else 0.0
        grid = GridArrays(xs, ys, zs, ny, nz, lat.blocked, lat.dirty)
        moves = Moves(offset, cell_offset, step_len, DIRS)
        via = np.full(n if any_angle else 0, -1, dtype=np.int32)
        # with few boxes the exact test is a few slab tests: cheaper than a pass over every cell
        sums = any_angle and len(checker.boxes) >= PREFIX_SUM_BOXES
        dirty_sum = _dirty_sums(lat.dirty, lat.shape) if sums else np.zeros(0, dtype=np.int32)
        open_set = OpenSet(g, parent, heap_node, heap_key, heap_pos, state, via, dirty_sum)
        links = GoalLinks(goal, goal_flag, goal_nodes, goal_costs, slack)
        weight = float(p.weight)   # an int weight would compile a second copy of both kernels
        _seed(weight, grid, moves, open_set, links, start_nodes, start_costs)
        outcome = _SEARCHING
        while outcome == _SEARCHING:
            if deadline.expired():
                break
            outcome = _search(int(p.expansions_per_slice), weight, grid, moves, open_set, links, tree, start)
        stats.expansions = int(state[1])
        stats.collision_checks += int(state[2])
        checker.checks += int(state[2])   # the checker counts every segment tested on it, as its own calls do
        if outcome == _EXHAUSTED:
            return Result(Status.NO_PATH, stats=stats)
        if outcome == _SEARCHING:
            return Result(Status.TIMEOUT, stats=stats)
        pts = _node_coords(_trace(parent, offset, via, state[3]), xs, ys, zs, ny, nz)
        stats.extra["grid_cost"] = float(g[n])  # the search's g of the goal
        return Result(Status.SOLVED, np.vstack([start, pts, goal]), stats=stats)


@numba.njit(cache=True, nogil=True)
def _node_coords(nodes, xs, ys, zs, ny, nz):
    """(n, 3) coordinates (m) of flat lattice node indices."""
    out = np.empty((nodes.shape[0], 3))
    for q in range(nodes.shape[0]):
        i, j, k = _split(nodes[q], ny, nz)
        out[q, 0], out[q, 1], out[q, 2] = xs[i], ys[j], zs[k]
    return out


@numba.njit(cache=True, nogil=True)
def _trace(parent, offset, via, last):
    """The lattice nodes from the one joined to the start to ``last``, following ``parent``
    (``via`` in an any-angle search)."""
    nodes = [last]
    if via.shape[0] > 0:
        while via[nodes[-1]] >= 0:
            nodes.append(via[nodes[-1]])
    else:
        while parent[nodes[-1]] != START_PARENT:
            nodes.append(nodes[-1] - offset[parent[nodes[-1]]])
    out = np.empty(len(nodes), dtype=np.int64)
    for q in range(len(nodes)):
        out[q] = nodes[len(nodes) - 1 - q]
    return out


@numba.njit(cache=True, nogil=True)
def _slack(goal_nodes, xs, ys, zs, ny, nz, goal):
    """How much the lattice norm of a goal link (from a node of ``goal_nodes`` to ``goal``) may
    exceed its Euclidean length, the link's cost (m): subtracted from the lattice norm
    heuristic, which then stays a lower bound through any link (the norm's triangle inequality)."""
    pts = _node_coords(goal_nodes, xs, ys, zs, ny, nz)
    worst = 0.0
    for q in range(pts.shape[0]):
        dx, dy, dz = pts[q, 0] - goal[0], pts[q, 1] - goal[1], pts[q, 2] - goal[2]
        worst = max(worst, lattice_norm(dx, dy, dz) - math.sqrt(dx * dx + dy * dy + dz * dz))
    return worst


@numba.njit(cache=True, nogil=True)
def _seed(weight, grid, moves, open_set, goal_links, nodes, costs):
    """Put the lattice nodes joined to the start on the heap, at their link costs (m)."""
    xs, ys, zs, ny, nz, _blocked, _dirty = grid
    uniform = moves.step_len.shape[0] > 0   # as in _search
    g, parent, heap_node, heap_key, heap_pos, state, via, _sum = open_set
    any_angle = via.shape[0] > 0
    goal, slack = goal_links.point, goal_links.slack
    pts = _node_coords(nodes, xs, ys, zs, ny, nz)
    size = state[0]
    for q in range(nodes.shape[0]):
        h = _heuristic(pts[q, 0] - goal[0], pts[q, 1] - goal[1], pts[q, 2] - goal[2], uniform and not any_angle, slack)
        g[nodes[q]] = costs[q]
        parent[nodes[q]] = START_PARENT
        if any_angle:
            via[nodes[q]] = -1
        size = heap_push(heap_node, heap_key, heap_pos, size, nodes[q], costs[q] + (weight + TIE_BREAK) * h)
    state[0] = size


@numba.njit(cache=True, nogil=True)
def _links(point, xs, ys, zs, blocked, ny, nz, boundary, tree):
    """Free lattice points joined to ``point`` by checked segments: the 3x3x3 block around it
    first, then blocks twice as wide (up to 65 points across) until some are visible. Returns
    (flat nodes, distances in m, segments tested)."""
    axes = (xs, ys, zs)
    idx = np.empty(3, dtype=np.int64)
    top = np.empty(3, dtype=np.int64)
    for a in range(3):
        ax = axes[a]
        idx[a] = min(max(np.searchsorted(ax, point[a]), 1), ax.shape[0] - 2)
        top[a] = ax.shape[0] - 2
    widest = max(xs.shape[0], max(ys.shape[0], zs.shape[0]))
    radius = 1
    tested = 0
    while True:
        nodes, costs, t = _visible_block(point, xs, ys, zs, blocked, ny, nz, np.maximum(idx - radius, 1),
                                         np.minimum(idx + radius, top), boundary, tree)
        tested += t
        if nodes.shape[0] or radius >= 32 or radius >= widest:
            return nodes, costs, tested
        radius *= 2


@numba.njit(cache=True, nogil=True)
def _visible_block(point, xs, ys, zs, blocked, ny, nz, lo, hi, boundary, tree):
    """Unblocked lattice points of the index block lo..hi (inclusive, per axis) that ``point``
    sees by a free segment: (flat nodes, distances in m, segments tested)."""
    count = (hi[0] - lo[0] + 1) * (hi[1] - lo[1] + 1) * (hi[2] - lo[2] + 1)
    nodes = np.empty(count, dtype=np.int64)
    costs = np.empty(count)
    found = 0
    tested = 0
    for i in range(lo[0], hi[0] + 1):
        for j in range(lo[1], hi[1] + 1):
            for k in range(lo[2], hi[2] + 1):
                node = (i * ny + j) * nz + k
                if blocked[node]:
                    continue
                tested += 1
                if segment_free_kernel(boundary, tree, point[0], point[1], point[2], xs[i], ys[j], zs[k]):
                    nodes[found] = node
                    dx, dy, dz = xs[i] - point[0], ys[j] - point[1], zs[k] - point[2]
                    costs[found] = math.sqrt(dx * dx + dy * dy + dz * dz)
                    found += 1
    return nodes[:found], costs[:found], tested
