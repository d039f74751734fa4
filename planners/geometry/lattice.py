"""Lattices over a map: even ones at a spacing, and ones with a plane through every narrow opening.

``build_lattice`` lays an even lattice over the boundary (padded by one blocked layer), marks
the points inside the boxes and the cells a box touches (their edges need the exact test);
``gap_lattice`` adds a plane through the middle of every opening narrower than the spacing,
between facing boxes or a box and the boundary (``narrow_gaps``), so a coarse lattice still
passes a narrow door. A* searches these (``planners.astar``), and Bi-RRT's lattice route is an
A* search on one (``planners.birrt``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from planners.geometry.kernels import ROUNDING_GUARD_M, read_only


@dataclass
class Lattice:
    """Lattice coordinates per axis, padded by one blocked layer on each side (no bounds checks)."""

    axes: list            # three arrays of padded coordinates, metres
    shape: tuple          # padded shape
    blocked: np.ndarray   # uint8, flat: 1 = lattice point in a box or in the padding
    dirty: np.ndarray     # uint8, flat: 1 = some box touches the cell [x_c, x_c+1] x ...


@numba.njit(cache=True, nogil=True)
def lattice_axis(lo, hi, r, extra):
    """Padded coordinates (m): interior points spaced r, centred in [lo, hi], and the
    coordinates ``extra`` (inside [lo, hi]) merged in, plus one point r outside each end of the
    even ones."""
    n = int(math.floor((hi - lo) / r + 1e-9)) + 1
    x0 = lo + ((hi - lo) - (n - 1) * r) / 2.0
    inner = np.empty(n + extra.shape[0])
    for i in range(n):
        inner[i] = min(max(x0 + r * i, lo), hi)
    first, last = inner[0] - r, inner[n - 1] + r
    inner[n:] = extra
    if extra.shape[0]:
        inner = np.unique(inner)
    out = np.empty(inner.shape[0] + 2)
    out[0], out[-1] = first, last
    out[1:-1] = inner
    return out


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


def build_lattice(boundary: np.ndarray, boxes: np.ndarray, r: float, deadline=None,
                  extra: list | None = None):
    """The padded lattice over ``boundary`` with ``boxes`` marked; None if ``deadline`` (anything
    with ``expired()``, e.g. ``planners.problem.Deadline``) expires first.

    ``extra``: per axis, more coordinates (m) to put lattice planes at besides the even ones
    (the lattice is then uneven: search it with ``search_lattice(..., spacing_m=None)``)."""
    none = np.zeros(0)
    axes = [lattice_axis(float(boundary[a]), float(boundary[a + 3]), float(r),
                         none if extra is None else np.asarray(extra[a], dtype=np.float64)) for a in range(3)]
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
    their middles middle[a, :counts[a]] and widths width[a, :counts[a]] (m). An axis whose box
    pairs less than ``narrower_than`` apart exceed ``budget`` is cluttered: counts[a] = -1;
    else it stops adding once its row is full, and looks no further along it."""
    n = boxes.shape[0]
    room = middle.shape[1]
    for a in range(3):
        b1, b2 = (a + 1) % 3, (a + 2) % 3
        order = orders[a]
        lows = boxes[order, a]
        # the pairs counted first, from the sorted low faces alone: a cluttered axis is known
        # after about budget / (pairs per box) boxes, without visiting a single pair
        first = np.empty(n, dtype=np.int64)
        last = np.empty(n, dtype=np.int64)
        pairs = 0
        for i in range(n):
            first[i] = np.searchsorted(lows, boxes[i, a + 3] + wider_than, side="right")
            last[i] = np.searchsorted(lows, boxes[i, a + 3] + narrower_than, side="left")
            pairs += last[i] - first[i]
            if pairs > budget:
                counts[a] = -1
                break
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
            for s in range(first[i], last[i]):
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
    boundary = read_only(np.ascontiguousarray(boundary, dtype=np.float64)[:6])
    most = np.ascontiguousarray(np.broadcast_to(np.asarray(most, dtype=np.int64), (3,)))
    middle = np.empty((3, GAP_BUFFER))
    width = np.empty((3, GAP_BUFFER))
    counts = np.zeros(3, dtype=np.int64)
    orders = low_face_orders(boxes) if orders is None else np.ascontiguousarray(orders, dtype=np.int64)
    _gap_middles(boundary, boxes, orders, 1e-9, float(narrower_than), middle, width, counts,
                 max(GAP_PAIRS_PER_BOX * len(boxes), GAP_PAIRS_FLOOR))
    picked = np.empty((3, GAP_BUFFER))
    picked_n = np.zeros(3, dtype=np.int64)
    _pick_gaps(middle, width, counts, boundary, most, picked, picked_n)
    return [picked[a, : picked_n[a]] for a in range(3)]


@numba.njit(cache=True, nogil=True)
def _pick_gaps(middle, width, counts, boundary, most, out, out_n):
    """Per axis a, the distinct middles of the ``most[a]`` narrowest gaps (of ``_gap_middles``)
    that lie inside the boundary, sorted: out[a, :out_n[a]]. A gap between boxes that reach
    beyond the boundary may lie outside it: no plane there."""
    for a in range(3):
        out_n[a] = 0
        if counts[a] <= 0:
            continue
        inside = np.empty(counts[a], dtype=np.int64)
        k = 0
        for i in range(counts[a]):
            if boundary[a] < middle[a, i] < boundary[a + 3]:
                inside[k] = i
                k += 1
        inside = inside[:k]
        order = inside[np.argsort(width[a, inside], kind="mergesort")][: most[a]]
        chosen = np.unique(middle[a, order])
        out[a, : chosen.shape[0]] = chosen
        out_n[a] = chosen.shape[0]


def gap_lattice(boundary: np.ndarray, boxes: np.ndarray, r: float, deadline=None,
                orders: np.ndarray | None = None) -> tuple[Lattice | None, int]:
    """The lattice at spacing ``r`` (m) with a plane through the middle of every opening
    narrower than ``r`` (``narrow_gaps``), except on an axis with more such openings than
    lattice planes (cluttered at this spacing, a forest: planes there would multiply the
    lattice, not open a passage). Returns (the lattice, or None if ``deadline`` expires first;
    the planes added: 0 = an even lattice). ``orders``: ``low_face_orders(boxes)``, if known."""
    boundary = np.asarray(boundary, dtype=np.float64)
    lines = np.floor((boundary[3:6] - boundary[:3]) / r + 1).astype(np.int64)
    gaps = narrow_gaps(boundary, boxes, r, lines + 1, orders)
    extra = [g if len(g) <= n else g[:0] for g, n in zip(gaps, lines)]
    planes = int(sum(len(g) for g in extra))
    return build_lattice(boundary, boxes, r, deadline, extra if planes else None), planes


EDGE_MARGIN_M = 1e-3   # how far outside each box face ``edge_lattice`` puts its plane
EDGE_SAMPLE = 4096     # boxes whose faces ``edge_lattice`` counts first, to refuse a large lattice cheaply


def edge_lattice(boundary: np.ndarray, boxes: np.ndarray, r: float, max_points: int, deadline=None,
                 orders: np.ndarray | None = None) -> Lattice | None:
    """The lattice at spacing ``r`` (m) with a plane ``EDGE_MARGIN_M`` outside every box face and
    through every opening narrower than ``r`` (all uneven): its points sit beside every box edge,
    so an any-angle route over it costs close to the taut length of its way round (a visibility
    graph over the edges, sampled at the planes). None when it would have more than
    ``max_points`` points (many boxes: the face planes multiply) or ``deadline`` expires."""
    boundary = np.asarray(boundary, dtype=np.float64)
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    lines = np.floor((boundary[3:6] - boundary[:3]) / r + 1).astype(np.int64)

    def too_many(planes: list) -> bool:
        return math.prod(float(len(e) + n + 2) for e, n in zip(planes, lines)) > max_points

    def planes(some: np.ndarray, more=((), (), ())) -> list:
        """Per axis, the distinct planes beside the faces of ``some`` boxes and at ``more``, inside the boundary."""
        out = []
        for a in range(3):
            f = np.concatenate([some[:, a] - EDGE_MARGIN_M, some[:, a + 3] + EDGE_MARGIN_M, more[a]])
            out.append(np.unique(f[(f > boundary[a]) & (f < boundary[a + 3])]))
        return out

    def too_many(per_axis: list) -> bool:
        return math.prod(float(len(e) + n + 2) for e, n in zip(per_axis, lines)) > max_points

    if too_many(planes(boxes[:EDGE_SAMPLE])):   # the first boxes' planes already are too many: refused cheaply
        return None
    extra = planes(boxes, narrow_gaps(boundary, boxes, r, lines + 1, orders))
    if too_many(extra):
        return None
    return build_lattice(boundary, boxes, r, deadline, extra)


def face_orders_of(checker) -> np.ndarray | None:
    """The checker's cached ``low_face_orders`` for ``gap_lattice``, or None for a checker
    without that cache (a test's own; ``gap_lattice`` then computes them)."""
    return checker.low_face_orders() if hasattr(checker, "low_face_orders") else None
