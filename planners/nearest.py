"""Nearest-neighbour structures of the Bi-RRT, compiled with numba: a uniform spatial hash per
tree (linked lists per cell, searched in growing shells, with a linear scan for sparse trees)
and a CSR cell index for k-nearest queries in a fixed point set.

Why a hash and not a k-d tree: the RRT inserts one vertex at a time and asks for the nearest
after every insertion, which a static tree cannot serve; ``scripts/bench_nn.py`` compares
them (docs/RESULTS.md, "Nearest neighbours").
"""
from __future__ import annotations

import math

import numba
import numpy as np

LINEAR_SCAN_BELOW = 64     # vertices: below this a linear scan beats the shell search


@numba.njit(cache=True, nogil=True)
def cell_coords(p, origin, inv_cell, dims):
    i = min(max(int((p[0] - origin[0]) * inv_cell), 0), dims[0] - 1)
    j = min(max(int((p[1] - origin[1]) * inv_cell), 0), dims[1] - 1)
    k = min(max(int((p[2] - origin[2]) * inv_cell), 0), dims[2] - 1)
    return i, j, k


@numba.njit(cache=True, nogil=True)
def cell_index(p, origin, inv_cell, dims):
    i, j, k = cell_coords(p, origin, inv_cell, dims)
    return (i * dims[1] + j) * dims[2] + k


@numba.njit(cache=True, nogil=True)
def hash_grid(boundary, cell, max_cells):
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
def group_by(keys, groups):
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
def insert(t, x, y, z, parent, P, PAR, NXT, HEAD, N, origin, inv_cell, dims):
    n = N[t]
    P[t, n, 0] = x
    P[t, n, 1] = y
    P[t, n, 2] = z
    PAR[t, n] = parent
    c = cell_index(P[t, n], origin, inv_cell, dims)
    NXT[t, n] = HEAD[t, c]
    HEAD[t, c] = n
    N[t] = n + 1
    return n


@numba.njit(cache=True, nogil=True)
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
def nearest(t, q, P, NXT, HEAD, N, origin, inv_cell, cell, dims, state):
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
    ci, cj, ck = cell_coords(q, origin, inv_cell, dims)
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
def k_nearest(u, pts, k, radius, shells, lo, inv, cell, dims, cell_start, members, best_v, best_d):
    """The up to ``k`` vertices nearest to vertex u within ``radius`` among the cells at most
    ``shells`` cells away (into best_v / best_d, squared distances, nearest first); returns
    how many. Stops early once every vertex not yet seen is farther than the k-th found.

    Approximate on purpose: the cells hold about k/8 vertices each, so the 27 around u usually
    hold the true k nearest, and searching further out (as the exact search did) cost the
    tower re-route 35 % more time for the same paths."""
    pu = pts[u]
    r2 = radius * radius
    found = 0
    ci, cj, cq = cell_coords(pu, lo, inv, dims)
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
