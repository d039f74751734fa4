#!/usr/bin/env python3
"""Nearest-neighbour structures for Bi-RRT, measured on the RRT access pattern.

Each step queries the nearest vertex to a uniform sample and inserts a vertex one step toward
it, as an extension does. Compared: a batched scipy cKDTree plus a linear buffer (rebuilt
every 256 vertices, called from Python), the compiled spatial hash of planners.birrt, and a
compiled linear scan. Prints medians of 3 repeats: ``bench_nn.py --map monza --steps 30000``.
"""
from __future__ import annotations

import sys
import time

import numba
import numpy as np
from scipy.spatial import cKDTree

import maps
from planners import birrt, nearest
from sim.cli import Parser, count, positive  # noqa: E402


def kdtree_buffer(samples, root, step, rebuild=256):
    pts = np.empty((len(samples) + 1, 3))
    pts[0] = root
    n, kd, kd_n = 1, None, 0
    for q in samples:
        best, best_d = -1, np.inf
        if kd is not None:
            best_d, best = kd.query(q)
            best_d *= best_d
        tail = pts[kd_n:n]
        if len(tail):
            d = ((tail - q) ** 2).sum(axis=1)
            i = int(np.argmin(d))
            if d[i] < best_d:
                best = kd_n + i
        v = q - pts[best]
        dist = np.sqrt(v @ v)
        pts[n] = q if dist <= step else pts[best] + v * (step / dist)
        n += 1
        if n - kd_n >= rebuild:
            kd, kd_n = cKDTree(pts[:n]), n
    return n


@numba.njit(cache=True)
def _hash_loop(samples, P, PAR, NXT, HEAD, N, origin, inv_cell, cell, dims, step):
    q_new = np.empty(3)
    work = np.zeros(9, dtype=np.int64)
    for s in range(samples.shape[0]):
        near = nearest.nearest(0, samples[s], P, NXT, HEAD, N, origin, inv_cell, cell, dims, work)
        birrt._steer(P[0, near], samples[s], step, q_new)
        nearest.insert(0, q_new[0], q_new[1], q_new[2], near, P, PAR, NXT, HEAD, N, origin, inv_cell, dims)
    return N[0]


@numba.njit(cache=True)
def _linear_loop(samples, P, step):
    n = 1
    q_new = np.empty(3)
    for s in range(samples.shape[0]):
        q = samples[s]
        best, best_d = 0, np.inf
        for v in range(n):
            d = (P[v, 0] - q[0]) ** 2 + (P[v, 1] - q[1]) ** 2 + (P[v, 2] - q[2]) ** 2
            if d < best_d:
                best, best_d = v, d
        birrt._steer(P[best], q, step, q_new)
        P[n] = q_new
        n += 1
    return n


def spatial_hash(samples, root, boundary, step):
    trees = birrt._Trees(root, root, boundary, step)
    while trees.P.shape[1] < len(samples) + 2:
        trees.grow_capacity()
    return _hash_loop(samples, trees.P, trees.PAR, trees.NXT, trees.HEAD, trees.N, trees.origin,
                      trees.inv_cell, trees.cell, trees.dims, step)


def linear(samples, root, step):
    P = np.empty((len(samples) + 1, 3))
    P[0] = root
    return _linear_loop(samples, P, step)


def main(argv=None) -> int:
    p = Parser(prog="bench_nn", description=__doc__)
    p.add_argument("--map", default="monza", help="bundled map name or map file (default monza)")
    p.add_argument("--steps", type=count(100, 10_000_000), default=30000,
                   help="extension steps: samples queried and vertices inserted (default 30000)")
    p.add_argument("--step", type=positive, default=1.5,
                   help="extension step length toward each sample, m (default 1.5)")
    args = p.parse_args(argv)
    try:
        m = maps.load_map(args.map)
    except maps.MapError as exc:
        p.error(str(exc))
    root = maps.scenario(args.map)[0] if args.map in maps.names() else (m.boundary[:3] + m.boundary[3:]) / 2
    rng = np.random.default_rng(0)
    samples = rng.uniform(m.boundary[:3], m.boundary[3:], (args.steps, 3))
    spatial_hash(samples[:100], root, m.boundary, args.step)  # compile
    linear(samples[:100], root, args.step)
    results = {}
    for name, fn in (("cKDTree + buffer (Python)", lambda: kdtree_buffer(samples, root, args.step)),
                     ("spatial hash (numba)", lambda: spatial_hash(samples, root, m.boundary, args.step)),
                     ("linear scan (numba)", lambda: linear(samples, root, args.step))):
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        results[name] = float(np.median(times))
    base = results["spatial hash (numba)"]
    for name, t in results.items():
        print(f"{args.map} {args.steps} steps: {name:28s} {t:8.3f} s  ({t / base:6.1f} x the hash)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
