"""Bring your own world: a mesh (STL, OBJ, PLY, glTF, ...) as a box map.

Voxelises the mesh with trimesh at a pitch, fills closed interiors (a sealed room becomes solid;
a room with a doorway stays free), merges the voxels greedily into few boxes
(``maps.voxels``) and checks the result exactly: the boxes, rasterised back, are the voxel set.
The boundary is the mesh's bounding box grown by a margin.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from maps.format import Map, MapError
from maps.voxels import greedy_boxes, rasterize, to_metres

DEFAULT_MAX_VOXELS = 50_000_000   # the voxel grid (1 byte each) plus trimesh's work must fit in memory


class MeshImportError(MapError):
    """The mesh cannot become a map: unreadable, empty, not a mesh, or a pitch that does not fit."""


@dataclass(frozen=True)
class ImportReport:
    """What the import did: voxel grid shape, occupied voxels on the surface and after the
    interior fill, and the boxes after merging."""

    grid_shape: tuple
    surface_voxels: int
    voxels: int
    boxes: int


def load_mesh(path: str | Path):
    """The mesh in ``path`` as one ``trimesh.Trimesh`` (a scene's geometry concatenated)."""
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise MeshImportError(f"{path}: no such file")
    try:
        loaded = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # trimesh raises many kinds for unreadable input
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise MeshImportError(f"{path}: not a readable mesh ({reason})") from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshImportError(f"{path}: not a triangle mesh (got {type(loaded).__name__})")
    if len(loaded.faces) == 0 or len(loaded.vertices) == 0:
        raise MeshImportError(f"{path}: the mesh is empty (no faces)")
    if not np.all(np.isfinite(loaded.vertices)):
        raise MeshImportError(f"{path}: the mesh has non-finite vertex coordinates")
    return loaded


def import_mesh(path: str | Path, pitch: float, margin: float = 1.0,
                max_voxels: float = DEFAULT_MAX_VOXELS) -> tuple[Map, ImportReport]:
    """The map of the mesh at ``path``: voxels of ``pitch`` metres, merged into boxes, inside a
    boundary ``margin`` metres around the mesh. Raises MeshImportError (one line) on bad input."""
    if isinstance(pitch, bool) or not isinstance(pitch, (int, float)) or not math.isfinite(pitch) or pitch <= 0:
        raise MeshImportError(f"--pitch must be a finite number > 0 (m), got {pitch}")
    if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not math.isfinite(margin) or margin < 0:
        raise MeshImportError(f"--margin must be a finite number >= 0 (m), got {margin}")
    mesh = load_mesh(path)
    extent = mesh.bounds[1] - mesh.bounds[0]
    cells = float(np.prod(np.floor(extent / pitch) + 2))
    if not cells <= max_voxels:
        raise MeshImportError(f"{path}: a {pitch:g} m pitch over a {' x '.join(f'{e:.3g}' for e in extent)} m mesh "
                              f"needs about {cells:.3g} voxels (limit {max_voxels:.3g}); use a larger --pitch")
    surface = mesh.voxelized(pitch)
    filled = surface.fill()
    occ = np.asarray(filled.matrix, dtype=bool)
    boxes_idx = greedy_boxes(occ)
    if not np.array_equal(rasterize(boxes_idx, occ.shape), occ):  # the exact self-check
        raise AssertionError("greedy merging lost or added voxels")
    origin = np.asarray(filled.transform[:3, 3], dtype=float) - pitch / 2.0
    blocks = to_metres(boxes_idx, origin, pitch)
    lo = np.minimum(mesh.bounds[0], blocks[:, :3].min(axis=0) if len(blocks) else mesh.bounds[0]) - margin
    hi = np.maximum(mesh.bounds[1], blocks[:, 3:].max(axis=0) if len(blocks) else mesh.bounds[1]) + margin
    world = Map(boundary=np.concatenate([lo, hi]), blocks=blocks, name=Path(path).stem)
    report = ImportReport(tuple(int(s) for s in occ.shape), int(np.asarray(surface.matrix).sum()), int(occ.sum()),
                          len(blocks))
    return world, report
