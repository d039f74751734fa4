"""Path post-processing shared by every planner: shortcutting, then continuous refinement.

Every segment a step proposes is checked with the planner's collision check before it is kept,
so a smoothed path is exactly as valid as the path it came from.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.problem import Deadline, path_length

# Sub-spaces a bend point may slide in: all of R^3, a face plane, or along an edge line.
_MASKS = np.array([[1, 1, 1], [0, 1, 1], [1, 0, 1], [1, 1, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)


@dataclass(frozen=True)
class SmoothingParams:
    """``enabled``: run at all; ``max_sweeps``: refinement sweeps over all bend points;
    ``tolerance``: a refinement stops when a sweep shortens the path by less than this fraction;
    ``steps``: step sizes tried per move (halving from the distance to the chord);
    ``max_rounds`` / ``round_tolerance``: subdivide-refine-shortcut rounds, stopped when a round
    gains less than this fraction of the length."""

    enabled: bool = True
    max_sweeps: int = 50
    tolerance: float = 1e-5
    steps: int = 10
    max_rounds: int = 10
    round_tolerance: float = 1e-4


def shortcut(path: np.ndarray, checker, deadline: Deadline | None = None) -> np.ndarray:
    """Greedy string pulling: from each kept point jump to the farthest point visible from it."""
    path = np.asarray(path, dtype=float)
    if len(path) <= 2:
        return path.copy()
    keep = [0]
    i = 0
    while i < len(path) - 1:
        if deadline is not None and deadline.expired():
            keep.extend(range(i + 1, len(path)))
            break
        later = path[i + 1:]
        free = checker.segments_free(np.broadcast_to(path[i], later.shape), later)
        # the next point is always reachable: it was a valid segment of the input path
        visible = np.flatnonzero(free)
        j = i + 1 + (int(visible[-1]) if len(visible) else 0)
        keep.append(j)
        i = j
    return path[keep]


def refine(path: np.ndarray, checker, params: SmoothingParams = SmoothingParams(),
           deadline: Deadline | None = None) -> np.ndarray:
    """Slide bend points to shorten the path, each move keeping both adjacent segments free.

    Alternates even and odd interior points (their neighbours stay fixed, so all of one parity
    are moved in one vectorised check). A point moves toward the chord of its neighbours, or
    down the length gradient restricted to a face plane or an edge line, which lets it slide
    along the (axis-aligned) box edges it wraps around.
    """
    path = np.array(path, dtype=float)
    if len(path) <= 2:
        return path
    factors = 0.5 ** np.arange(params.steps)
    for _sweep in range(params.max_sweeps):
        before = path_length(path)
        for parity in (1, 2):
            if deadline is not None and deadline.expired():
                return path
            idx = np.arange(parity, len(path) - 1, 2)
            if not len(idx):
                continue
            path[idx] = _best_moves(path[idx - 1], path[idx], path[idx + 1], factors, checker)
        after = path_length(path)
        if before - after <= params.tolerance * max(after, 1e-12):
            break
    return path


def _best_moves(a: np.ndarray, p: np.ndarray, b: np.ndarray, factors: np.ndarray, checker) -> np.ndarray:
    n = len(p)
    ab = b - a
    denom = np.maximum((ab ** 2).sum(axis=1), 1e-300)
    t = np.clip(((p - a) * ab).sum(axis=1) / denom, 0.0, 1.0)
    chord = a + t[:, None] * ab
    to_chord = chord - p
    reach = np.linalg.norm(to_chord, axis=1)
    ua = _unit(p - a)
    ub = _unit(p - b)
    grad = -(ua + ub)                                 # descent direction of |p-a| + |p-b|
    # (n, D, 3): toward the chord, and down the gradient in each sub-space, scaled to the chord distance
    dirs = np.concatenate([to_chord[:, None, :]] + [(_unit(grad * mask) * reach[:, None])[:, None, :]
                                                     for mask in _MASKS], axis=1)
    cand = p[:, None, None, :] + dirs[:, :, None, :] * factors[None, None, :, None]  # (n, D, S, 3)
    cand = cand.reshape(n, -1, 3)
    if len(checker.boxes):
        cand = np.concatenate([cand, _edge_candidates(a, p, b, checker.boxes)], axis=1)
    k = cand.shape[1]
    aa = np.repeat(a, k, axis=0)
    bb = np.repeat(b, k, axis=0)
    flat = cand.reshape(-1, 3)
    free = checker.segments_free(aa, flat) & checker.segments_free(flat, bb)
    free = free.reshape(n, k)
    cost = np.linalg.norm(cand - a[:, None], axis=2) + np.linalg.norm(cand - b[:, None], axis=2)
    cost = np.where(free, cost, np.inf)
    best = np.argmin(cost, axis=1)
    current = np.linalg.norm(p - a, axis=1) + np.linalg.norm(p - b, axis=1)
    best_cost = cost[np.arange(n), best]
    better = best_cost < current
    out = p.copy()
    out[better] = cand[np.arange(n), best][better]
    return out


EDGE_OFFSET_M = 1e-7   # how far outside a box edge a bend point is put (the boxes are closed)
EDGE_BOXES = 2         # nearest boxes whose edges are tried for each bend point


def _edge_candidates(a: np.ndarray, p: np.ndarray, b: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Exact optima of |q-a| + |q-b| for q on the nearest axis-parallel edges of the nearest boxes.

    A taut path among boxes bends on box edges. For q = o + t*u on a line, with a and b at
    line parameters t_a, t_b and distances r_a, r_b from it, the optimum is
    t* = (t_a r_b + t_b r_a) / (r_a + r_b) (unfold b into a's half-plane), clamped to the edge.
    Returns (n, 3 * EDGE_BOXES, 3) candidates, offset EDGE_OFFSET_M outside the edge.
    """
    n = len(p)
    lo, hi = boxes[:, :3], boxes[:, 3:]
    gap = np.maximum(np.maximum(lo[None] - p[:, None], p[:, None] - hi[None]), 0.0)
    near = np.argsort((gap ** 2).sum(axis=2), axis=1)[:, :EDGE_BOXES]          # (n, K)
    blo, bhi = lo[near], hi[near]                                              # (n, K, 3)
    pp = p[:, None, :]
    # for the two axes across an edge, the nearer box side; outward sign for the offset
    use_hi = np.abs(pp - bhi) < np.abs(pp - blo)
    side = np.where(use_hi, bhi, blo)
    sign = np.where(use_hi, 1.0, -1.0)
    out = []
    for axis in range(3):
        others = [i for i in range(3) if i != axis]
        ta, tb = a[:, None, axis], b[:, None, axis]
        ra = np.sqrt(sum((a[:, None, i] - side[:, :, i]) ** 2 for i in others))
        rb = np.sqrt(sum((b[:, None, i] - side[:, :, i]) ** 2 for i in others))
        denom = ra + rb
        t = np.where(denom > 0, (ta * rb + tb * ra) / np.where(denom > 0, denom, 1.0), pp[:, :, axis])
        t = np.clip(t, blo[:, :, axis], bhi[:, :, axis])
        q = np.empty_like(side)
        q[:, :, axis] = t
        for i in others:
            q[:, :, i] = side[:, :, i] + sign[:, :, i] * EDGE_OFFSET_M
        out.append(q)
    return np.concatenate(out, axis=1).reshape(n, -1, 3)


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, norm, out=np.zeros_like(v), where=norm > 0)


def subdivide(path: np.ndarray, checker) -> np.ndarray:
    """Insert the midpoint of every segment (more freedom for refinement).

    A rounded midpoint is not exactly on its segment; where that makes a half touch a box (the
    segment grazed it within the rounding guard), the midpoint is left out.
    """
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return path.copy()
    mids = (path[:-1] + path[1:]) / 2
    ok = checker.segments_free(path[:-1], mids) & checker.segments_free(mids, path[1:])
    out = [path[0]]
    for i in range(len(mids)):
        if ok[i]:
            out.append(mids[i])
        out.append(path[i + 1])
    return np.array(out)


def smooth_path(path: np.ndarray, checker, params: SmoothingParams = SmoothingParams(),
                deadline: Deadline | None = None) -> tuple[np.ndarray, dict]:
    """Shortcut, subdivide, refine, shortcut again. Returns the path and its statistics."""
    raw_length = path_length(path)
    stats = {"raw_length": raw_length, "raw_vertices": int(len(path))}
    rounds = 0
    if params.enabled and len(path) > 2:
        path = shortcut(path, checker, deadline)
        stats["shortcut_length"] = path_length(path)
        for rounds in range(1, params.max_rounds + 1):
            before = path_length(path)
            path = shortcut(refine(subdivide(path, checker), checker, params, deadline), checker, deadline)
            if before - path_length(path) <= params.round_tolerance * before:
                break
            if deadline is not None and deadline.expired():
                break
    stats["smoothing_rounds"] = rounds
    stats["final_length"] = path_length(path)
    stats["final_vertices"] = int(len(path))
    return np.asarray(path, dtype=float), stats
