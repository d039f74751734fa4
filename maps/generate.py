"""Generated worlds for tests and scale benchmarks: split maps and random forests."""
from __future__ import annotations

import numpy as np

from maps.format import Map


def split_map(m: Map, k: int) -> Map:
    """``m`` with every block split into k x k x k equal blocks (same free space, same colours).

    Neighbouring pieces share faces exactly where their cut planes meet, so a path planned in
    the split map must have the same length as in the original."""
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    blocks = np.asarray(m.blocks, dtype=float)
    if k == 1 or not len(blocks):
        return Map(m.boundary, blocks, m.colors, name=m.name if k == 1 else f"{m.name}_split{k}")
    t = np.arange(k + 1) / k
    lo, hi = blocks[:, :3], blocks[:, 3:]
    # cut planes per block and axis: lo + t * (hi - lo), the last one exactly hi
    cuts = lo[:, :, None] + t[None, None, :] * (hi - lo)[:, :, None]
    cuts[:, :, -1] = hi
    i, j, q = (g.reshape(-1) for g in np.meshgrid(np.arange(k), np.arange(k), np.arange(k), indexing="ij"))
    n = len(blocks)
    b = np.repeat(np.arange(n), k ** 3)
    ii, jj, qq = np.tile(i, n), np.tile(j, n), np.tile(q, n)
    pieces = np.stack([cuts[b, 0, ii], cuts[b, 1, jj], cuts[b, 2, qq],
                       cuts[b, 0, ii + 1], cuts[b, 1, jj + 1], cuts[b, 2, qq + 1]], axis=1)
    return Map(m.boundary, pieces, np.repeat(np.asarray(m.colors), k ** 3, axis=0), name=f"{m.name}_split{k}")


def random_forest(count: int, rng: np.random.Generator, density_per_m2: float = 0.05,
                  height_m: float = 10.0) -> Map:
    """``count`` upright boxes (0.2-2 m wide, 1 m to ``height_m`` tall) scattered at a constant
    density over a square whose area grows with the count."""
    side = float(np.sqrt(count / density_per_m2))
    xy = rng.uniform(0, side, (count, 2))
    size = rng.uniform(0.2, 2.0, (count, 2))
    top = rng.uniform(1.0, height_m, (count, 1))
    blocks = np.hstack([xy, np.zeros((count, 1)), np.minimum(xy + size, side), top])
    return Map([0, 0, 0, side, side, height_m], blocks, name=f"forest{count}")
