"""A reference shortest path among boxes, for the tests and the held-out benchmark: slow, simple and close.

A visibility graph over points sampled along every edge of the boxes inflated by the clearance
(each point set just outside its edge), Dijkstra from start to goal, then each bend of that path
slid along its own edge to the minimum (golden-section, one bend at a time, a move kept only when
both its segments are free). Shares with the package only its exact segment checker, which
tests/reference.py checks independently.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from planners.collision import segments_free_arrays
from planners.geometry.merge import merge_boxes

OFFSET_M = 1e-6


def _edge_points(boxes: np.ndarray, spacing: float):
    """Points along the 12 edges of each box, set OFFSET_M outside both faces; with each point
    its edge: (axis, fixed point, lo, hi)."""
    pts, edges = [], []
    for box in boxes:
        lo, hi = box[:3], box[3:]
        for axis in range(3):
            u, v = [d for d in range(3) if d != axis]
            n = max(2, int(math.ceil((hi[axis] - lo[axis]) / spacing)) + 1)
            ts = np.linspace(lo[axis], hi[axis], n)
            for su in (-1, 1):
                for sv in (-1, 1):
                    base = np.empty(3)
                    base[u] = (hi[u] if su > 0 else lo[u]) + su * OFFSET_M
                    base[v] = (hi[v] if sv > 0 else lo[v]) + sv * OFFSET_M
                    for t in ts:
                        p = base.copy()
                        p[axis] = t
                        pts.append(p)
                        edges.append((axis, base, lo[axis], hi[axis]))
    return np.array(pts).reshape(-1, 3), edges


def _length(path) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def reference_shortest(world, start, goal, clearance: float = 0.01, spacing: float = 0.25):
    """(length in m, path) of a near-shortest path from start to goal keeping ``clearance``."""
    boundary = np.asarray(world.boundary, float).reshape(6)
    boxes = merge_boxes(np.asarray(world.blocks, float).reshape(-1, 6))
    inflated = np.hstack([boxes[:, :3] - clearance, boxes[:, 3:] + clearance])
    pts, edges = _edge_points(inflated, spacing)
    free = segments_free_arrays(boundary, inflated, pts, pts)
    keep = np.flatnonzero(free)
    nodes = np.vstack([np.asarray(start, float), np.asarray(goal, float), pts[keep]])
    node_edge = [None, None] + [edges[k] for k in keep]
    n = len(nodes)
    ii, jj = np.triu_indices(n, 1)
    ok = np.zeros(len(ii), bool)
    for s in range(0, len(ii), 1 << 20):
        ok[s:s + (1 << 20)] = segments_free_arrays(boundary, inflated, nodes[ii[s:s + (1 << 20)]],
                                                   nodes[jj[s:s + (1 << 20)]])
    w = np.linalg.norm(nodes[ii[ok]] - nodes[jj[ok]], axis=1)
    graph = csr_matrix((np.concatenate([w, w]), (np.concatenate([ii[ok], jj[ok]]), np.concatenate([jj[ok], ii[ok]]))),
                       shape=(n, n))
    dist, pred = dijkstra(graph, indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        return math.inf, None
    order = [1]
    while order[-1] != 0:
        order.append(int(pred[order[-1]]))
    order.reverse()
    path = nodes[order].copy()
    support = [node_edge[k] for k in order]
    _slide(path, support, boundary, inflated)
    return _length(path), path


def _slide(path, support, boundary, boxes, sweeps: int = 400) -> None:
    """Each bend to the minimum along its edge, one at a time, keeping both its segments free."""
    def free(a, p, b):
        return bool(np.all(segments_free_arrays(boundary, boxes, np.array([a, p]), np.array([p, b]))))

    for _ in range(sweeps):
        gained = 0.0
        for i in range(1, len(path) - 1):
            axis, base, lo, hi = support[i]
            a, b = path[i - 1], path[i + 1]

            def at(t):
                p = base.copy()
                p[axis] = t
                return p

            def cost(t):
                p = at(t)
                return np.linalg.norm(p - a) + np.linalg.norm(p - b)

            x0, x1 = lo, hi
            for _ in range(60):   # golden section: |p-a| + |p-b| is convex in t
                m0, m1 = x0 + 0.382 * (x1 - x0), x0 + 0.618 * (x1 - x0)
                if cost(m0) < cost(m1):
                    x1 = m1
                else:
                    x0 = m0
            best = 0.5 * (x0 + x1)
            now = path[i][axis]
            for _ in range(40):   # as far toward the minimum as stays free
                if cost(best) < cost(now) and free(a, at(best), b):
                    gained += cost(now) - cost(best)
                    path[i] = at(best)
                    break
                best = 0.5 * (best + now)
        if gained < 1e-12:
            break
