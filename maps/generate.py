"""Generated worlds for tests and benchmarks: split maps, random forests and walled worlds."""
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


def walled_world(rng: np.random.Generator, side_m: float = 20.0, height_m: float = 4.0, walls: int = 6,
                 door_min_m: float = 0.5, door_max_m: float = 1.5, boxes: int = 8) -> Map:
    """A square room with ``walls`` full-height walls (0.2 m thick, at least 6 m long, along x
    or y), each with one door ``door_min_m``-``door_max_m`` wide, and ``boxes`` floating boxes
    (0.5-2.5 m a side): the kind of world where a sampling planner's trees pick a doorway."""
    if not 0 < door_min_m <= door_max_m:
        raise ValueError(f"need 0 < door_min_m <= door_max_m, got {door_min_m}, {door_max_m}")
    blocks = []
    for _ in range(walls):
        axis = int(rng.integers(2))
        pos = rng.uniform(2, side_m - 2)
        lo, hi = sorted(rng.uniform(0, side_m, 2))
        if hi - lo < 6:
            lo, hi = (lo, lo + 6) if lo + 6 <= side_m else (side_m - 6, side_m)
        width = rng.uniform(door_min_m, door_max_m)
        door = rng.uniform(lo, max(lo, hi - width))
        for a, b in ((lo, door), (door + width, hi)):
            if b - a < 0.1:
                continue
            blocks.append([pos, a, 0, pos + 0.2, b, height_m] if axis == 0 else [a, pos, 0, b, pos + 0.2, height_m])
    for _ in range(boxes):
        c = rng.uniform([0, 0, 0], [side_m, side_m, height_m])
        half = rng.uniform(0.5, 2.5, 3) / 2
        blocks.append(list(np.concatenate([c - half, c + half])))
    return Map([0, 0, 0, side_m, side_m, height_m], np.array(blocks, dtype=float).reshape(-1, 6), name="walled")
