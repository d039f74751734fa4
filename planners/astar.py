"""Weighted A* on a 26-connected lattice with exact edge checks.

Corrections to the seed report (section III.B): a move by d in {-1,0,1}^3 costs its true length
r*|d| (r, sqrt2 r, sqrt3 r), so the Euclidean heuristic is consistent and cost <= w * optimal;
every traversed edge r*k -> r*k' is itself checked against the closed (inflated) boxes; and
start and goal join the lattice through checked segments, so the path begins exactly at the
start and ends exactly at the goal.

Why numba: a grid search is a tight loop of heap operations and neighbour relaxations that
numpy cannot vectorise. Compiling it keeps every array indexed by cell (no dicts of tuples),
about 24 bytes a cell, and makes it as fast as a compiled Dijkstra (scikit-image's
MCP_Geometric) on the same grid. Edges are checked lazily: a cell that no box touches is free
for every edge inside it (one byte lookup); only cells that a box touches run the exact slab
test, against the boxes of an 8x8x8-cell bin.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numba
import numpy as np

from planners.collision import ROUNDING_GUARD_M, segment_hits_box
from planners.heap import CLOSED, heap_pop, heap_push
from planners.pipeline import Planner
from planners.problem import Deadline, Problem, ResourceLimit, Result, Status
from planners.smoothing import SmoothingParams

log = logging.getLogger(__name__)

BYTES_PER_CELL = 31  # g 8, heap key 8, heap node 4, heap position 4, parent, blocked, dirty, goal flag
BIN = 8
START_PARENT = 26
_SEARCHING, _FOUND, _EXHAUSTED = 0, 1, 2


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
        if not (math.isfinite(self.weight) and self.weight >= 1):
            raise ValueError(f"weight must be a number >= 1, got {self.weight}")
        if not (math.isfinite(self.resolution_m) and self.resolution_m > 0):
            raise ValueError(f"resolution must be a number > 0 m, got {self.resolution_m}")


# ----------------------------------------------------------------------------------------
# lattice


@dataclass
class Lattice:
    """Lattice coordinates per axis, padded by one blocked layer on each side (no bounds checks)."""

    axes: list            # three arrays of padded coordinates, metres
    shape: tuple          # padded shape
    blocked: np.ndarray   # uint8, flat: 1 = lattice point in a box or in the padding
    dirty: np.ndarray     # uint8, flat: 1 = some box touches the cell [x_c, x_c+1] x ...
    bin_start: np.ndarray
    bin_boxes: np.ndarray
    bin_shape: tuple


def lattice_axis(lo: float, hi: float, r: float) -> np.ndarray:
    """Padded coordinates: interior points spaced r, centred in [lo, hi], plus one outside each end."""
    n = int(math.floor((hi - lo) / r + 1e-9)) + 1
    x0 = lo + ((hi - lo) - (n - 1) * r) / 2.0
    inner = x0 + r * np.arange(n)
    inner = np.clip(inner, lo, hi)
    return np.concatenate([[inner[0] - r], inner, [inner[-1] + r]])


def grid_cells(boundary: np.ndarray, r: float) -> int:
    return int(np.prod([int(math.floor((boundary[a + 3] - boundary[a]) / r + 1e-9)) + 3 for a in range(3)],
                       dtype=np.float64))


def build_lattice(boundary: np.ndarray, boxes: np.ndarray, r: float) -> Lattice:
    axes = [lattice_axis(boundary[a], boundary[a + 3], r) for a in range(3)]
    shape = tuple(len(ax) for ax in axes)
    blocked = np.zeros(shape, dtype=np.uint8)
    blocked[0, :, :] = blocked[-1, :, :] = 1
    blocked[:, 0, :] = blocked[:, -1, :] = 1
    blocked[:, :, 0] = blocked[:, :, -1] = 1
    dirty = np.zeros(shape, dtype=np.uint8)
    bin_shape = tuple((s + BIN - 1) // BIN for s in shape)
    bin_lists: dict[int, list[int]] = {}
    grow = 2 * ROUNDING_GUARD_M
    for b, box in enumerate(boxes):
        pts, cells = [], []
        for a, ax in enumerate(axes):
            lo, hi = box[a], box[a + 3]
            pts.append(slice(np.searchsorted(ax, lo, "left"), np.searchsorted(ax, hi, "right")))
            c_lo = max(int(np.searchsorted(ax, lo - grow, "left")) - 1, 0)
            c_hi = min(int(np.searchsorted(ax, hi + grow, "right")) - 1, len(ax) - 2)
            cells.append((c_lo, c_hi))
        blocked[tuple(pts)] = 1
        if any(c_lo > c_hi for c_lo, c_hi in cells):
            continue
        dirty[tuple(slice(c_lo, c_hi + 1) for c_lo, c_hi in cells)] = 1
        ranges = [range(c_lo // BIN, c_hi // BIN + 1) for c_lo, c_hi in cells]
        for bi in ranges[0]:
            for bj in ranges[1]:
                for bk in ranges[2]:
                    bin_lists.setdefault((bi * bin_shape[1] + bj) * bin_shape[2] + bk, []).append(b)
    nbins = int(np.prod(bin_shape))
    counts = np.zeros(nbins + 1, dtype=np.int64)
    for key, lst in bin_lists.items():
        counts[key + 1] = len(lst)
    bin_start = np.cumsum(counts)
    bin_boxes = np.zeros(int(bin_start[-1]), dtype=np.int32)
    for key, lst in bin_lists.items():
        bin_boxes[bin_start[key]:bin_start[key] + len(lst)] = lst
    return Lattice(axes, shape, blocked.reshape(-1), dirty.reshape(-1), bin_start, bin_boxes, bin_shape)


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
def _edge_free(u, v, d_cell, xs, ys, zs, ny, nz, boxes, bin_start, bin_boxes, bny, bnz):
    sx = ny * nz
    ui, uj, uk = u // sx, (u // nz) % ny, u % nz
    vi, vj, vk = v // sx, (v // nz) % ny, v % nz
    ci, cj, ck = d_cell // sx, (d_cell // nz) % ny, d_cell % nz
    b = ((ci // 8) * bny + (cj // 8)) * bnz + (ck // 8)
    ax, ay, az = xs[ui], ys[uj], zs[uk]
    bx, by, bz = xs[vi], ys[vj], zs[vk]
    for s in range(bin_start[b], bin_start[b + 1]):
        if segment_hits_box(ax, ay, az, bx, by, bz, boxes[bin_boxes[s]]):
            return False
    return True


@numba.njit(cache=True, nogil=True)
def _search(budget, weight, goal, xs, ys, zs, ny, nz, blocked, dirty, boxes, bin_start, bin_boxes,
            bny, bnz, offset, cell_offset, step_len, g, parent, heap_node, heap_key, heap_pos,
            state, goal_flag, goal_nodes, goal_costs):
    """Run up to ``budget`` expansions. ``state``: [heap size, expansions, checks, best goal node].

    Node ``len(blocked)`` is the virtual goal; it is reached from the lattice nodes in
    ``goal_nodes`` at the extra cost ``goal_costs``.
    """
    size = state[0]
    expansions = state[1]
    checks = state[2]
    goal_node = blocked.shape[0]
    sx = ny * nz
    gx, gy, gz = goal[0], goal[1], goal[2]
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
            ng = gu + step_len[d]
            if heap_pos[v] != 0 and ng >= g[v]:
                continue
            if dirty[u + cell_offset[d]]:
                checks += 1
                if not _edge_free(u, v, u + cell_offset[d], xs, ys, zs, ny, nz, boxes, bin_start,
                                  bin_boxes, bny, bnz):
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

    def __init__(self, params: AStarParams = AStarParams()):
        super().__init__(params)

    def describe(self) -> dict:
        return {"weight": self.params.weight, "resolution": self.params.resolution_m}

    def preflight(self, problem: Problem) -> None:
        """Raise ResourceLimit if the grid for ``problem`` would not fit, before anything is allocated."""
        p = self.params
        cells = grid_cells(np.asarray(problem.map.boundary, float), p.resolution_m)
        need = cells * BYTES_PER_CELL
        if need > p.max_grid_bytes or cells >= 2**31 - 2:  # node indices are int32
            raise ResourceLimit(
                f"a {p.resolution_m:g} m grid over this map has {cells:.3g} cells and needs about "
                f"{need / 1e9:.1f} GB (limit {p.max_grid_bytes / 1e9:.1f} GB); use a coarser --resolution")

    def search(self, problem: Problem, checker, rng, deadline: Deadline) -> Result:
        """The grid search alone: returns the raw (unsmoothed) path. ``rng`` is unused."""
        p = self.params
        start, goal = problem.start, problem.goal
        stats = {"expansions": 0, "nodes": 0, "collision_checks": 0}
        self.preflight(problem)
        if checker.segment_free(start, goal):
            stats["collision_checks"] = 1
            return Result(Status.SOLVED, np.array([start, goal]), stats=stats)
        lat = build_lattice(checker.boundary, checker.boxes, p.resolution_m)
        if deadline.expired():
            return Result(Status.TIMEOUT, stats=stats)
        n = lat.blocked.shape[0]
        stats["nodes"] = int(n - lat.blocked.sum())
        _dirs, offset, cell_offset = _directions(lat.shape)
        step_len = np.linalg.norm(_dirs, axis=1) * p.resolution_m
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
        for node, cost in zip(start_nodes, start_costs):
            g[node] = cost
            parent[node] = START_PARENT
            h = np.linalg.norm(self._coord(lat, node) - goal)
            size = heap_push(heap_node, heap_key, heap_pos, size, node, cost + p.weight * h)
        state[0] = size
        goal_flag = np.zeros(n, dtype=np.uint8)
        goal_flag[goal_nodes] = 1
        xs, ys, zs = lat.axes
        outcome = _SEARCHING
        while outcome == _SEARCHING:
            if deadline.expired():
                break
            outcome = _search(p.expansions_per_slice, p.weight, goal, xs, ys, zs, lat.shape[1], lat.shape[2],
                              lat.blocked, lat.dirty, checker.boxes, lat.bin_start, lat.bin_boxes,
                              lat.bin_shape[1], lat.bin_shape[2], offset, cell_offset, step_len, g, parent,
                              heap_node, heap_key, heap_pos, state, goal_flag, goal_nodes, goal_costs)
        stats["expansions"] = int(state[1])
        stats["collision_checks"] += int(state[2])
        if outcome == _EXHAUSTED:
            return Result(Status.NO_PATH, stats=stats)
        if outcome == _SEARCHING:
            return Result(Status.TIMEOUT, stats=stats)
        nodes = [int(state[3])]
        while parent[nodes[-1]] != START_PARENT:
            nodes.append(nodes[-1] - int(offset[parent[nodes[-1]]]))
        nodes.reverse()
        pts = np.array([self._coord(lat, v) for v in nodes])
        stats["grid_cost"] = float(g[n])
        return Result(Status.SOLVED, np.vstack([start, pts, goal]), stats=stats)

    @staticmethod
    def _coord(lat: Lattice, node: int) -> np.ndarray:
        ny, nz = lat.shape[1], lat.shape[2]
        return np.array([lat.axes[0][node // (ny * nz)], lat.axes[1][(node // nz) % ny], lat.axes[2][node % nz]])

    def _connect(self, lat: Lattice, point: np.ndarray, checker, stats) -> tuple[np.ndarray, np.ndarray]:
        """Free lattice points joined to ``point`` by checked segments: the 3x3x3 block around it
        first, then blocks twice as wide (up to 65 points across) until some are visible."""
        idx = [int(np.clip(np.searchsorted(ax, c), 1, len(ax) - 2)) for ax, c in zip(lat.axes, point)]
        ny, nz = lat.shape[1], lat.shape[2]
        radius = 1
        while True:
            ranges = [np.arange(max(i - radius, 1), min(i + radius, s - 2) + 1) for i, s in zip(idx, lat.shape)]
            I, J, K = (a.reshape(-1) for a in np.meshgrid(*ranges, indexing="ij"))
            nodes = (I * ny + J) * nz + K
            open_ = lat.blocked[nodes] == 0
            nodes = nodes[open_]
            pts = np.stack([lat.axes[0][I], lat.axes[1][J], lat.axes[2][K]], axis=1)[open_]
            if len(nodes):
                free = checker.segments_free(np.broadcast_to(point, pts.shape), pts)
                stats["collision_checks"] += len(pts)
                if free.any():
                    return nodes[free].astype(np.int64), np.linalg.norm(pts[free] - point, axis=1)
            if radius >= 32 or radius >= max(lat.shape):
                return np.zeros(0, dtype=np.int64), np.zeros(0)
            radius *= 2
