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


# ----------------------------------------------------------------------------------------
# held-out worlds: kinds unlike the bundled maps, where a shortest path bends round box edges
# between lattice planes. Each returns (map, start, goal), seeded by ``rng``.

def _wall_x(x: float, thick: float, y0: float, y1: float, z0: float, z1: float) -> list:
    return [x, y0, z0, x + thick, y1, z1]


def thin_walls(rng: np.random.Generator, walls: int = 5, gap_m: float = 1.6) -> tuple[Map, np.ndarray, np.ndarray]:
    """Walls 5 cm thick across x, each with one door (0.6-1.2 m wide) near alternating sides."""
    side_y, height = 8.0, 3.0
    blocks = []
    for i in range(walls):
        x = 1.5 + i * gap_m + rng.uniform(-0.2, 0.2)
        w = rng.uniform(0.6, 1.2)
        y = rng.uniform(0.3, 2.5) if i % 2 == 0 else rng.uniform(side_y - 2.5 - w, side_y - 0.3 - w)
        blocks += [_wall_x(x, 0.05, 0, y, 0, height), _wall_x(x, 0.05, y + w, side_y, 0, height)]
    x_end = 1.5 + walls * gap_m + 0.5
    start = np.array([0.5, rng.uniform(2, 6), rng.uniform(0.5, 2.5)])
    goal = np.array([x_end - 0.4, rng.uniform(2, 6), rng.uniform(0.5, 2.5)])
    return Map([0, 0, 0, x_end, side_y, height], np.array(blocks), name="thin_walls"), start, goal


def slit_walls(rng: np.random.Generator, walls: int = 4) -> tuple[Map, np.ndarray, np.ndarray]:
    """Walls 10-20 cm thick across x, each with one vertical slit 8-20 cm wide at a random y."""
    side_y, height = 6.0, 3.0
    blocks = []
    x = 1.0
    for _ in range(walls):
        thick, w = rng.uniform(0.1, 0.2), rng.uniform(0.08, 0.2)
        y = rng.uniform(0.5, side_y - 0.5 - w)
        blocks += [_wall_x(x, thick, 0, y, 0, height), _wall_x(x, thick, y + w, side_y, 0, height)]
        x += thick + rng.uniform(0.8, 2.0)
    start = np.array([0.4, rng.uniform(1, 5), rng.uniform(0.5, 2.5)])
    goal = np.array([x + 0.4, rng.uniform(1, 5), rng.uniform(0.5, 2.5)])
    return Map([0, 0, 0, x + 0.8, side_y, height], np.array(blocks), name="slit_walls"), start, goal


def bug_trap(rng: np.random.Generator) -> tuple[Map, np.ndarray, np.ndarray]:
    """A cage open on the side away from the goal, the start inside it, the goal behind it."""
    s = rng.uniform(1.5, 2.5)        # cage side
    t = 0.1                          # wall thickness
    cx, cy, cz = 4.0, 4.0, 2.0
    lo, hi = np.array([cx - s / 2, cy - s / 2, cz - s / 2]), np.array([cx + s / 2, cy + s / 2, cz + s / 2])
    blocks = [
        [hi[0], lo[1], lo[2], hi[0] + t, hi[1], hi[2]],            # the wall facing the goal (+x)
        [lo[0], lo[1] - t, lo[2], hi[0] + t, lo[1], hi[2]],        # -y
        [lo[0], hi[1], lo[2], hi[0] + t, hi[1] + t, hi[2]],        # +y
        [lo[0], lo[1] - t, lo[2] - t, hi[0] + t, hi[1] + t, lo[2]],   # floor
        [lo[0], lo[1] - t, hi[2], hi[0] + t, hi[1] + t, hi[2] + t],   # roof
    ]
    start = np.array([hi[0] - 0.3, cy + rng.uniform(-0.3, 0.3), cz + rng.uniform(-0.3, 0.3)])
    goal = np.array([hi[0] + rng.uniform(1.0, 2.5), cy + rng.uniform(-1, 1), cz + rng.uniform(-1, 1)])
    return Map([0, 0, 0, 9, 8, 4.5], np.array(blocks), name="bug_trap"), start, goal


def pillar_forest(rng: np.random.Generator, pillars: int = 30) -> tuple[Map, np.ndarray, np.ndarray]:
    """Upright pillars 0.1-0.5 m wide and 1.5-3 m tall (some not reaching the 3 m roof)."""
    side = 8.0
    xy = rng.uniform(1.0, side - 1.0, (pillars, 2))
    half = rng.uniform(0.05, 0.25, (pillars, 2))
    top = np.where(rng.random(pillars) < 0.7, 3.0, rng.uniform(1.5, 2.8, pillars))
    blocks = np.column_stack([xy - half, np.zeros(pillars), xy + half, top])
    start = np.array([0.3, rng.uniform(0.5, side - 0.5), rng.uniform(0.5, 2.5)])
    goal = np.array([side - 0.3, rng.uniform(0.5, side - 0.5), rng.uniform(0.5, 2.5)])
    blocks = blocks[[_keeps_clear(b, start, goal) for b in blocks]]
    return Map([0, 0, 0, side, side, 3.0], blocks, name="pillars"), start, goal


def shelves(rng: np.random.Generator, units: int = 3) -> tuple[Map, np.ndarray, np.ndarray]:
    """A room of shelving units: posts and 2 cm boards at random heights, aisles between them;
    the start under a board of the first unit, the goal above a board of the last."""
    depth, length, height = 0.6, 4.0, 3.0
    blocks = []
    boards = []
    for u in range(units):
        x = 1.0 + u * 1.6
        for y in (0.5, 0.5 + length - 0.05):
            blocks.append([x, y, 0, x + depth, y + 0.05, height])           # posts
        levels = np.sort(rng.uniform(0.4, height - 0.3, 3))
        for z in levels:
            y0 = rng.uniform(0.5, 1.5)
            blocks.append([x, y0, z, x + depth, 0.5 + length, z + 0.02])  # boards, some short
        boards.append((x, levels))
    (x0, lv0), (x1, lv1) = boards[0], boards[-1]
    start = np.array([x0 + depth / 2, 3.5, lv0[1] - 0.15])
    goal = np.array([x1 + depth / 2, 2.5, lv1[1] + 0.15])
    if not all(_keeps_clear(np.asarray(b), start, goal) for b in blocks):
        return shelves(rng, units)   # a board too close to the start or the goal: draw again
    m = Map([0, 0, 0, 1.0 + units * 1.6 + 0.5, length + 1.0, height], np.array(blocks), name="shelves")
    return m, start, goal


def _keeps_clear(box, *points, margin: float = 0.1) -> bool:
    return all(np.any(p < box[:3] - margin) or np.any(p > box[3:] + margin) for p in points)


HELD_OUT = {"thin_walls": thin_walls, "slit_walls": slit_walls, "bug_trap": bug_trap,
            "pillars": pillar_forest, "shelves": shelves}
