"""Weighted A* on a 26-connected lattice with exact edge checks.

Corrections to the ECE276B course report this project started from (its section III.B): a move by d in {-1,0,1}^3 costs its true length
r*|d| (r, sqrt2 r, sqrt3 r), so the Euclidean heuristic is consistent and cost <= w * optimal;
every traversed edge r*k -> r*k' is itself checked against the closed (inflated) boxes; and
start and goal join the lattice through checked segments, so the path begins exactly at the
start and ends exactly at the goal.

Why numba: a grid search is a tight loop of heap operations and neighbour relaxations that
numpy cannot vectorise. Compiling it keeps every array indexed by cell (no dicts of tuples),
about 24 bytes a cell, and makes it as fast as a compiled Dijkstra (scikit-image's
MCP_Geometric) on the same grid. Edges are checked lazily: a cell that no box touches is free
for every edge inside it (one byte lookup); only cells that a box touches run the exact slab
test, through the checker's box tree (``planners.collision.BoxTree``).
"""
from __future__ import annotations

import logging
import math
from collections import namedtuple
from dataclasses import dataclass, field

import numba
import numpy as np

from planners.collision import ROUNDING_GUARD_M, checker_arrays, segment_free_kernel, tree_hits
from planners.heap import CLOSED, heap_pop, heap_push
from planners.pipeline import Planner
from planners.problem import Deadline, Problem, ResourceLimit, Result, Stats, Status, check_number
from planners.smoothing import SmoothingParams

log = logging.getLogger(__name__)

BYTES_PER_CELL = 28  # g 8, heap key 8, heap node 4, heap position 4, parent, blocked, dirty and goal flag 1 each
MAX_WEIGHT = 1e6   # beyond this, f = g + w*h orders nodes by h alone: greedy search already
START_PARENT = 26  # parent code of lattice nodes joined to the start (0-25 are the 26 move directions)
_SEARCHING, _FOUND, _EXHAUSTED = 0, 1, 2

# The compiled search takes its arrays in named bundles, so two cannot be swapped unnoticed.
# numba compiles the field access away: the call costs the same as with flat arguments.
GridArrays = namedtuple("GridArrays", "xs ys zs ny nz blocked dirty")  # padded axes (m), flat uint8 flags
# per direction: node step, cell step, length (m; empty on an uneven lattice), (dx, dy, dz)
Moves = namedtuple("Moves", "offset cell_offset step_len dirs")
OpenSet = namedtuple("OpenSet", "g parent heap_node heap_key heap_pos state")  # g in m; see _search for state
GoalLinks = namedtuple("GoalLinks", "point flag nodes costs")  # goal (m), lattice nodes that see it, their costs (m)


@dataclass(frozen=True)
class AStarParams:
    """``weight`` w >= 1 of f = g + w*h; ``resolution_m`` lattice spacing in metres;
    ``max_grid_bytes`` refuse grids whose search arrays would exceed this;
    ``expansions_per_slice`` how often (in expansions) the time limit is checked."""

    weight: float = 1.0
    resolution_m: float = 0.1
    max_grid_bytes: float = 4e9
    expansions_per_slice: int = 200_000
    smoothing: SmoothingParams = field(default_factory=SmoothingParams)

    def __post_init__(self) -> None:
        check_number(self.weight, "weight", minimum=1, maximum=MAX_WEIGHT)
        check_number(self.resolution_m, "resolution", "m", above=0)
        check_number(self.max_grid_bytes, "max grid bytes", above=0)
        check_number(self.expansions_per_slice, "expansions per slice", minimum=1, integer=True)


# ----------------------------------------------------------------------------------------
# lattice


@dataclass
class Lattice:
    """Lattice coordinates per axis, padded by one blocked layer on each side (no bounds checks)."""

    axes: list            # three arrays of padded coordinates, metres
    shape: tuple          # padded shape
    blocked: np.ndarray   # uint8, flat: 1 = lattice point in a box or in the padding
    dirty: np.ndarray     # uint8, flat: 1 = some box touches the cell [x_c, x_c+1] x ...


def lattice_axis(lo: float, hi: float, r: float) -> np.ndarray:
    """Padded coordinates: interior points spaced r, centred in [lo, hi], plus one outside each end."""
    n = int(math.floor((hi - lo) / r + 1e-9)) + 1
    x0 = lo + ((hi - lo) - (n - 1) * r) / 2.0
    inner = x0 + r * np.arange(n)
    inner = np.minimum(np.maximum(inner, lo), hi)
    return np.concatenate([[inner[0] - r], inner, [inner[-1] + r]])


def grid_cells(boundary: np.ndarray, r: float) -> float:
    """Lattice points (padding included) over ``boundary`` at spacing ``r``, as a float: it may be
    astronomically large (or inf) for a bad resolution, and is refused before any int is made."""
    b = [float(v) for v in boundary]
    return math.prod(math.floor(min((b[a + 3] - b[a]) / float(r), 1e300) + 1e-9) + 3.0 for a in range(3))


@numba.njit(cache=True, nogil=True)
def _mark_boxes(xs, ys, zs, boxes, first, last, grow, blocked, dirty):
    """Mark boxes[first:last]: the lattice points inside each (blocked) and the cells it or its
    rounding guard touches (dirty: their edges need the exact test). Both arrays are 3-D."""
    axes = (xs, ys, zs)
    lo_p = np.empty(3, dtype=np.int64)
    hi_p = np.empty(3, dtype=np.int64)
    lo_c = np.empty(3, dtype=np.int64)
    hi_c = np.empty(3, dtype=np.int64)
    for b in range(first, last):
        empty = False
        for a in range(3):
            ax = axes[a]
            lo, hi = boxes[b, a], boxes[b, a + 3]
            lo_p[a] = np.searchsorted(ax, lo, side="left")
            hi_p[a] = np.searchsorted(ax, hi, side="right")
            lo_c[a] = max(np.searchsorted(ax, lo - grow, side="left") - 1, 0)
            hi_c[a] = min(np.searchsorted(ax, hi + grow, side="right") - 1, ax.shape[0] - 2)
            empty = empty or lo_c[a] > hi_c[a]
        blocked[lo_p[0]:hi_p[0], lo_p[1]:hi_p[1], lo_p[2]:hi_p[2]] = 1
        if not empty:
            dirty[lo_c[0]:hi_c[0] + 1, lo_c[1]:hi_c[1] + 1, lo_c[2]:hi_c[2] + 1] = 1


BOXES_PER_CHUNK = 50_000   # lattice marking checks the deadline between chunks of this many boxes


def build_lattice(boundary: np.ndarray, boxes: np.ndarray, r: float, deadline: Deadline | None = None,
                  extra: list | None = None):
    """The padded lattice over ``boundary`` with ``boxes`` marked; None if ``deadline`` expires first.

    ``extra``: per axis, more coordinates (m) to put lattice planes at besides the even ones
    (the lattice is then uneven: search it with ``search_lattice(..., spacing_m=None)``)."""
    axes = [lattice_axis(boundary[a], boundary[a + 3], r) for a in range(3)]
    if extra is not None:
        axes = [np.concatenate([[ax[0]], np.unique(np.concatenate([ax[1:-1], np.asarray(e, float)])), [ax[-1]]])
                for ax, e in zip(axes, extra)]
    shape = tuple(len(ax) for ax in axes)
    blocked = np.zeros(shape, dtype=np.uint8)
    blocked[0, :, :] = blocked[-1, :, :] = 1
    blocked[:, 0, :] = blocked[:, -1, :] = 1
    blocked[:, :, 0] = blocked[:, :, -1] = 1
    dirty = np.zeros(shape, dtype=np.uint8)
    boxes = np.ascontiguousarray(boxes, dtype=np.float64).reshape(-1, 6)
    for first in range(0, len(boxes), BOXES_PER_CHUNK):
        if deadline is not None and deadline.expired():
            return None
        _mark_boxes(axes[0], axes[1], axes[2], boxes, first, min(first + BOXES_PER_CHUNK, len(boxes)),
                    2 * ROUNDING_GUARD_M, blocked, dirty)
    return Lattice(axes, shape, blocked.reshape(-1), dirty.reshape(-1))


@numba.njit(cache=True, nogil=True)
def _gap_middles(boundary, boxes, orders, wider_than, narrower_than, middle, width, counts, budget):
    """Per axis a, the gaps narrower than ``narrower_than`` (and wider than ``wider_than``) m
    along a between two boxes whose cross-sections overlap, or between a box and the boundary:
    their middles middle[a, :counts[a]] and widths width[a, :counts[a]] (m). Stops adding to an
    axis once its row is full, and looks no further along it; an axis whose box pairs less
    than ``narrower_than`` apart exceed ``budget`` is cluttered: counts[a] = -1."""
    n = boxes.shape[0]
    room = middle.shape[1]
    for a in range(3):
        b1, b2 = (a + 1) % 3, (a + 2) % 3
        order = orders[a]
        lows = boxes[order, a]
        pairs = 0
        for i in range(n):
            if counts[a] >= room or counts[a] < 0:
                break
            for side in range(2):
                gap = boxes[i, a] - boundary[a] if side == 0 else boundary[a + 3] - boxes[i, a + 3]
                if wider_than < gap < narrower_than and counts[a] < room:
                    middle[a, counts[a]] = boundary[a] + gap / 2 if side == 0 else boundary[a + 3] - gap / 2
                    width[a, counts[a]] = gap
                    counts[a] += 1
            # the boxes whose low face lies within the gap widths above box i's high face
            lo_i = np.searchsorted(lows, boxes[i, a + 3] + wider_than, side="right")
            hi_i = np.searchsorted(lows, boxes[i, a + 3] + narrower_than, side="left")
            pairs += hi_i - lo_i
            if pairs > budget:
                counts[a] = -1
                break
            for s in range(lo_i, hi_i):
                j = order[s]
                gap = boxes[j, a] - boxes[i, a + 3]
                if not wider_than < gap < narrower_than or counts[a] >= room:
                    continue
                if (min(boxes[i, b1 + 3], boxes[j, b1 + 3]) > max(boxes[i, b1], boxes[j, b1])
                        and min(boxes[i, b2 + 3], boxes[j, b2 + 3]) > max(boxes[i, b2], boxes[j, b2])):
                    middle[a, counts[a]] = boxes[i, a + 3] + gap / 2
                    width[a, counts[a]] = gap
                    counts[a] += 1


GAP_BUFFER = 4096   # gaps collected per axis before the narrowest are kept
GAP_PAIRS_PER_BOX = 8        # box pairs an axis may examine per box before it counts as cluttered ...
GAP_PAIRS_FLOOR = 100_000    # ... and at least this many (a map of up to 447 boxes is never cut short)


def low_face_orders(boxes: np.ndarray) -> np.ndarray:
    """(3, N): the boxes' indices sorted by their low face along x, y and z (``narrow_gaps``'s
    index; a checker keeps it, see ``planners.collision.BoxChecker.low_face_orders``)."""
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    return np.ascontiguousarray(np.stack([np.argsort(b[:, a], kind="stable") for a in range(3)]), dtype=np.int64)


def narrow_gaps(boundary: np.ndarray, boxes: np.ndarray, narrower_than: float, most=64, orders=None) -> list:
    """Per axis, the middles (m) of the ``most`` (an int, or one per axis) narrowest openings
    narrower than ``narrower_than`` m: between two boxes facing each other along the axis, or
    between a box and the boundary, inside the boundary. A lattice coarser than such an opening may have no point in
    it; a plane through its middle gives it one. Boxes sorted by their low face, so the cost
    is O(n log n) plus the pairs less than ``narrower_than`` apart along the axis, at most
    GAP_PAIRS_PER_BOX per box (and GAP_PAIRS_FLOOR): an axis with more is cluttered at this
    width (a forest, or pieces of boxes stacked along it) and gets no gaps, whatever the box
    count. An axis stops
    at the first ``GAP_BUFFER`` gaps found; ``most`` then picks the narrowest of those.
    ``orders``: ``low_face_orders(boxes)``, when already known."""
    boxes = np.ascontiguousarray(boxes, dtype=np.float64).reshape(-1, 6)
    boundary = np.ascontiguousarray(boundary, dtype=np.float64)[:6]
    most = np.broadcast_to(np.asarray(most, dtype=np.int64), (3,))
    middle = np.zeros((3, GAP_BUFFER))
    width = np.zeros((3, GAP_BUFFER))
    counts = np.zeros(3, dtype=np.int64)
    orders = low_face_orders(boxes) if orders is None else np.ascontiguousarray(orders, dtype=np.int64)
    _gap_middles(boundary, boxes, orders, 1e-9, float(narrower_than), middle, width, counts,
                 max(GAP_PAIRS_PER_BOX * len(boxes), GAP_PAIRS_FLOOR))
    out = []
    for a in range(3):
        if counts[a] < 0:
            out.append(np.zeros(0))
            continue
        # a gap between boxes that reach beyond the boundary may lie outside it: no plane there
        inside = np.flatnonzero((middle[a, : counts[a]] > boundary[a]) & (middle[a, : counts[a]] < boundary[a + 3]))
        order = inside[np.argsort(width[a, inside], kind="stable")][: int(most[a])]
        out.append(np.unique(middle[a, order]))
    return out


def _directions(shape):
    sy, sx = shape[2], shape[1] * shape[2]
    dirs = np.array([(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
                     if (dx, dy, dz) != (0, 0, 0)], dtype=np.int64)
    offset = dirs[:, 0] * sx + dirs[:, 1] * sy + dirs[:, 2]
    low = np.minimum(dirs, 0)
    cell_offset = low[:, 0] * sx + low[:, 1] * sy + low[:, 2]
    return dirs, offset, cell_offset


# ----------------------------------------------------------------------------------------
# compiled search


@numba.njit(cache=True, nogil=True)
def _edge_free(u, v, xs, ys, zs, ny, nz, tree):
    sx = ny * nz
    ui, uj, uk = u // sx, (u // nz) % ny, u % nz
    vi, vj, vk = v // sx, (v // nz) % ny, v % nz
    return not tree_hits(tree, xs[ui], ys[uj], zs[uk], xs[vi], ys[vj], zs[vk])


@numba.njit(cache=True, nogil=True)
def _search(budget, weight, grid, moves, open_set, goal_links, tree):
    """Run up to ``budget`` expansions. ``open_set.state``: [heap size, expansions, checks, best
    goal node].

    Node ``len(blocked)`` is the virtual goal; it is reached from the lattice nodes in
    ``goal_links.nodes`` at the extra cost ``goal_links.costs``.
    """
    xs, ys, zs, ny, nz, blocked, dirty = grid
    offset, cell_offset, step_len, dirs = moves
    g, parent, heap_node, heap_key, heap_pos, state = open_set
    goal, goal_flag, goal_nodes, goal_costs = goal_links
    size = state[0]
    expansions = state[1]
    checks = state[2]
    goal_node = blocked.shape[0]
    sx = ny * nz
    gx, gy, gz = goal[0], goal[1], goal[2]
    uniform = step_len.shape[0] > 0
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
        gu = g[u]
        if not uniform:
            ui, uj, uk = u // sx, (u // nz) % ny, u % nz
            xu, yu, zu = xs[ui], ys[uj], zs[uk]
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
            if uniform:
                ng = gu + step_len[d]
            else:   # an uneven lattice: the edge's own length
                ex = xs[ui + dirs[d, 0]] - xu
                ey = ys[uj + dirs[d, 1]] - yu
                ez = zs[uk + dirs[d, 2]] - zu
                ng = gu + math.sqrt(ex * ex + ey * ey + ez * ez)
            if heap_pos[v] != 0 and ng >= g[v]:
                continue
            if dirty[u + cell_offset[d]]:
                checks += 1
                if not _edge_free(u, v, xs, ys, zs, ny, nz, tree):
                    continue
            g[v] = ng
            parent[v] = d
            vi, vj, vk = v // sx, (v // nz) % ny, v % nz
            dx, dy, dz = xs[vi] - gx, ys[vj] - gy, zs[vk] - gz
            h = math.sqrt(dx * dx + dy * dy + dz * dz)
            size = heap_push(heap_node, heap_key, heap_pos, size, v, ng + weight * h)
    state[0] = size
    state[1] = expansions
    state[2] = checks
    return result


# ----------------------------------------------------------------------------------------
# planner


class AStar(Planner):
    """Weighted A* planner; ``solve(problem, checker=None)`` returns a ``Result``.

    ``checker`` (default: the problem's boxes inflated by its clearance) must expose
    ``boundary`` and ``boxes``, from which the lattice is built, and ``segments_free``.
    """

    name = "astar"
    reported = {"weight": "weight", "resolution": "resolution_m"}

    def __init__(self, params: AStarParams = AStarParams()):
        super().__init__(params)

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
        """The grid search alone: returns the raw (unsmoothed) path. ``rng`` is unused."""
        p = self.params
        start, goal = problem.start, problem.goal
        stats = Stats()
        self.preflight(problem)
        if checker.segment_free(start, goal):
            stats.collision_checks = 1
            return Result(Status.SOLVED, np.array([start, goal]), stats=stats)
        boundary, _ = checker_arrays(checker)
        lat = build_lattice(boundary, checker.boxes, p.resolution_m, deadline)
        if lat is None or deadline.expired():
            return Result(Status.TIMEOUT, stats=stats)
        return self.search_lattice(problem, checker, lat, deadline, stats, p.resolution_m)

    def search_lattice(self, problem: Problem, checker, lat: Lattice, deadline: Deadline, stats: Stats,
                       spacing_m: float | None) -> Result:
        """The search on a lattice built by ``build_lattice`` at even ``spacing_m`` (None: an
        uneven lattice, each edge costing its own length): the raw path start..goal (no
        straight-line shortcut, no size check: ``search`` does those)."""
        p = self.params
        start, goal = problem.start, problem.goal
        _, tree = checker_arrays(checker)
        n = lat.blocked.shape[0]
        stats.nodes = int(n - lat.blocked.sum())
        _dirs, offset, cell_offset = _directions(lat.shape)
        step_len = np.linalg.norm(_dirs, axis=1) * spacing_m if spacing_m is not None else np.zeros(0)
        g = np.empty(n + 1)                            # valid where heap_pos != 0
        parent = np.empty(n, dtype=np.int8)            # valid where heap_pos != 0
        heap_node = np.empty(n + 1, dtype=np.int32)
        heap_key = np.empty(n + 1, dtype=np.float64)
        heap_pos = np.zeros(n + 1, dtype=np.int32)
        state = np.array([0, 0, 0, -1], dtype=np.int64)
        size = 0
        start_nodes, start_costs = self._connect(lat, start, checker, stats)
        goal_nodes, goal_costs = self._connect(lat, goal, checker, stats)
        if not len(start_nodes) or not len(goal_nodes):
            which = "start" if not len(start_nodes) else "goal"
            log.info("astar: no lattice point visible from the %s", which)
            return Result(Status.NO_PATH, stats=stats)
        h = np.linalg.norm(self._coords(lat, start_nodes) - goal, axis=1)
        for node, cost, key in zip(start_nodes.tolist(), start_costs.tolist(), (start_costs + p.weight * h).tolist()):
            g[node] = cost
            parent[node] = START_PARENT
            size = heap_push(heap_node, heap_key, heap_pos, size, node, key)
        state[0] = size
        goal_flag = np.zeros(n, dtype=np.uint8)
        goal_flag[goal_nodes] = 1
        grid = GridArrays(*lat.axes, lat.shape[1], lat.shape[2], lat.blocked, lat.dirty)
        moves = Moves(offset, cell_offset, step_len, _dirs)
        open_set = OpenSet(g, parent, heap_node, heap_key, heap_pos, state)
        links = GoalLinks(goal, goal_flag, goal_nodes, goal_costs)
        outcome = _SEARCHING
        while outcome == _SEARCHING:
            if deadline.expired():
                break
            outcome = _search(p.expansions_per_slice, p.weight, grid, moves, open_set, links, tree)
        stats.expansions = int(state[1])
        stats.collision_checks += int(state[2])
        if outcome == _EXHAUSTED:
            return Result(Status.NO_PATH, stats=stats)
        if outcome == _SEARCHING:
            return Result(Status.TIMEOUT, stats=stats)
        nodes = [int(state[3])]
        while parent[nodes[-1]] != START_PARENT:
            nodes.append(nodes[-1] - int(offset[parent[nodes[-1]]]))
        nodes.reverse()
        pts = self._coords(lat, np.array(nodes, dtype=np.int64))
        stats.extra["grid_cost"] = float(g[n])  # the search's g of the goal
        return Result(Status.SOLVED, np.vstack([start, pts, goal]), stats=stats)

    @staticmethod
    def _coords(lat: Lattice, nodes: np.ndarray) -> np.ndarray:
        """(n, 3) coordinates (m) of flat lattice node indices."""
        ny, nz = lat.shape[1], lat.shape[2]
        return np.stack([lat.axes[0][nodes // (ny * nz)], lat.axes[1][(nodes // nz) % ny], lat.axes[2][nodes % nz]],
                        axis=1)

    def _connect(self, lat: Lattice, point: np.ndarray, checker, stats: Stats) -> tuple[np.ndarray, np.ndarray]:
        """Free lattice points joined to ``point`` by checked segments: the 3x3x3 block around it
        first, then blocks twice as wide (up to 65 points across) until some are visible."""
        idx = np.array([min(max(int(np.searchsorted(ax, c)), 1), len(ax) - 2) for ax, c in zip(lat.axes, point)])
        top = np.array(lat.shape) - 2
        boundary, tree = checker_arrays(checker)
        point = np.asarray(point, dtype=np.float64)
        radius = 1
        while True:
            nodes, costs, tested = _visible_block(point, *lat.axes, lat.blocked, lat.shape[1], lat.shape[2],
                                                  np.maximum(idx - radius, 1), np.minimum(idx + radius, top),
                                                  boundary, tree)
            checker.checks += tested
            stats.collision_checks += tested
            if len(nodes):
                return nodes, costs
            if radius >= 32 or radius >= max(lat.shape):
                return np.zeros(0, dtype=np.int64), np.zeros(0)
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
