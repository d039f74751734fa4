"""Level of detail for pictures of large maps: what a picture costs depends on its pixels, not
on the box count.

A map whose surface fits a picture's quads is drawn as it is (merged: a map split into many
boxes draws as the original). A larger one is split in two: the boxes drawn as boxes (the
largest first, walls and floors that read as surfaces, then those nearest the path, a sixth of
the picture's quads in all) and the rest, drawn as the occupied cells of a coarse grid (cubic
cells, ``cells`` along the boundary's longest side, coarsened until their surface fits the
picture's quads too), each cell shaded by how many of the boxes it holds.
Boxes too small to cover a pixel (under ``TINY_REL`` of the map's size) are shown as cells
too, even when all are drawn. The cells are a picture of where the rest are, drawn
translucent; nothing is planned on them.
Choosing costs O(boxes) array work (a k-d tree of the box centres, asked from the path);
drawing costs what the bounded parts cost.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from maps import Map
from planners.geometry.polyline import points_along
from sim.views.mesh import Surface, surface

MERGE_LIMIT = 240_000        # up to this many boxes, a map whose merged surface fits is drawn whole
GRID_CELLS = 64              # cells along the boundary's longest side, at the finest
LARGE_SHARE = 0.5            # of the boxes drawn as boxes, at most this share goes to the largest
CELL_SHADES = 4              # the cells' shades of grey: the more boxes a cell holds, the darker
TINY_REL = 2e-3              # a box whose largest side is under this share of the map's is shown as cells too
PATH_SAMPLES = 400           # points along the path whose nearest boxes are drawn as boxes


@dataclass(frozen=True)
class Detail:
    """A map as a picture draws it: ``surface`` (the quads of the boxes drawn as boxes),
    ``shown`` (how many boxes those are), ``cells`` (the occupied cells' surface standing for
    the others, or None when every box is drawn), ``hidden`` (how many boxes the cells stand
    for) and ``cell_m`` (their size, m)."""

    surface: Surface
    shown: int
    cells: Surface | None = None
    hidden: int = 0
    cell_m: float = 0.0

    @property
    def summary(self) -> str:
        if self.cells is None:
            return f"{self.shown} boxes"
        return f"{self.shown} boxes drawn as boxes, the other {self.hidden:,} as {self.cell_m:.3g} m cells"


def level_of_detail(world_map, path, max_quads: int, cells: int = GRID_CELLS) -> Detail:
    """The map's boxes split for a picture that draws at most ``max_quads`` quads of boxes and
    about as many of cells (see the module docstring); ``path`` (K, 3) metres."""
    blocks = np.asarray(world_map.blocks, dtype=float).reshape(-1, 6)
    boundary = np.asarray(world_map.boundary, dtype=float)
    extent = float(np.max(boundary[3:] - boundary[:3]))
    tiny = np.max(blocks[:, 3:] - blocks[:, :3], axis=1) < TINY_REL * extent
    whole = None
    if len(blocks) * 6 <= max_quads:
        whole = surface(world_map)
    elif len(blocks) <= MERGE_LIMIT:   # merging shared and coplanar faces may bring it under the cap
        whole = surface(world_map)
        whole = whole if len(whole) <= max_quads else None
    if whole is not None:
        if not tiny.any():
            return Detail(whole, len(blocks))
        exact, rest = np.arange(len(blocks)), tiny     # drawn, and shown as cells too: a pixel would miss them
        shown = whole
    else:
        colors = np.asarray(world_map.colors, dtype=float).reshape(-1, 3)
        exact = _chosen(blocks, np.asarray(path, dtype=float).reshape(-1, 3), max_quads // 6)
        rest = np.ones(len(blocks), dtype=bool)
        rest[exact] = False
        shown = surface(Map(boundary=boundary, blocks=blocks[exact], colors=colors[exact]))
    n = cells
    while True:
        surf = _cell_surface(blocks[rest], boundary, extent / n)
        if len(surf) <= max_quads or n <= 4:
            return Detail(shown, len(exact), surf, int(rest.sum()), extent / n)
        n //= 2


def _chosen(blocks: np.ndarray, path: np.ndarray, count: int) -> np.ndarray:
    """Indices of the boxes drawn as boxes: the largest by their second-largest side (a wall or
    a floor, not a rod) up to ``LARGE_SHARE`` of ``count``, then the nearest the path."""
    side = np.sort(blocks[:, 3:] - blocks[:, :3], axis=1)[:, 1]
    large = int(count * LARGE_SHARE)
    big = np.argpartition(-side, large)[:large] if large < len(blocks) else np.arange(len(blocks))
    big = big[side[big] > 0]
    taken = np.zeros(len(blocks), dtype=bool)
    taken[big] = True
    need = count - len(big)
    left = np.flatnonzero(~taken)
    if need <= 0 or not len(left):
        return np.sort(big)
    from scipy.spatial import cKDTree  # on first use: a small map's run does not pay its 0.3 s import

    samples = points_along(path, PATH_SAMPLES)[1]
    # the k nearest boxes of each point along the path, closest first: spread along the whole path
    tree = cKDTree(0.5 * (blocks[left, :3] + blocks[left, 3:]))
    k = min(len(left), max(1, -(-2 * need // len(samples))))
    while True:
        dist, idx = tree.query(samples, k=k)
        dist, idx = np.asarray(dist).reshape(-1), np.asarray(idx).reshape(-1)
        order = idx[np.argsort(dist, kind="stable")]
        _, first = np.unique(order, return_index=True)
        if len(first) >= need or k == len(left):   # the samples' neighbours overlap: ask for more
            break
        k = min(len(left), 2 * k)
    near = left[order[np.sort(first)][:need]]
    return np.sort(np.concatenate([big, near]))


def _cell_surface(blocks: np.ndarray, boundary: np.ndarray, cell: float) -> Surface:
    """The surface of the grid cells (of size ``cell`` m from the boundary's low corner) that
    meet any of ``blocks``, each cell grey by how many boxes meet it (``CELL_SHADES`` shades)."""
    lo = boundary[:3]
    shape = np.maximum(np.ceil((boundary[3:] - lo) / cell).astype(int), 1)
    if not len(blocks):
        return surface(Map(boundary=boundary, blocks=np.zeros((0, 6))))
    i0 = np.clip(np.floor((blocks[:, :3] - lo) / cell).astype(int), 0, shape - 1)
    i1 = np.clip(np.floor((blocks[:, 3:] - lo) / cell).astype(int), 0, shape - 1) + 1
    # each box adds 1 over its range of cells: 8 signed corners of a difference array, summed up
    ext = shape + 1
    diff = np.zeros(int(np.prod(ext)))
    for corner in range(8):
        pick = [(corner >> a) & 1 for a in range(3)]
        idx = [np.where(pick[a], i1[:, a], i0[:, a]) for a in range(3)]
        flat = np.ravel_multi_index(idx, ext)
        sign = -1.0 if sum(pick) % 2 else 1.0
        diff += sign * np.bincount(flat, minlength=len(diff))
    count = diff.reshape(ext).cumsum(0).cumsum(1).cumsum(2)[:-1, :-1, :-1]
    occupied = np.argwhere(count > 0.5)
    if not len(occupied):
        return surface(Map(boundary=boundary, blocks=np.zeros((0, 6))))
    held = count[tuple(occupied.T)]
    edges = np.quantile(held, np.linspace(0, 1, CELL_SHADES + 1)[1:-1])
    grey = 200.0 - 110.0 * np.searchsorted(edges, held, side="right") / max(CELL_SHADES - 1, 1)
    corner = lo + occupied * cell
    cell_boxes = np.hstack([corner, np.minimum(corner + cell, boundary[3:])])
    return surface(Map(boundary=boundary, blocks=cell_boxes, colors=np.repeat(grey[:, None], 3, axis=1)))
