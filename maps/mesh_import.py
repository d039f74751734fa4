"""Bring your own world: a mesh (STL, OBJ, PLY, glTF, ...) as a box map, covering the mesh.

What the importer guarantees, or it refuses (``MeshImportError``, one line):

- **Every point of the mesh's surface lies inside the written boxes** (closed boxes, exactly as
  written in the map file's numbers). A voxel of the grid is occupied when its closed cell
  touches a triangle (an exact separating-axis test on the cell grown by a rounding guard), so
  the surface is covered whatever its slope; walls come out up to a pitch thicker, never
  thinner. After writing, every triangle's vertices, edge points and interior points (a dozen
  each) are checked against the written boxes, and a miss is refused, not written.
- Closed interiors are filled: a voxel that cannot be reached from outside the grid through
  free voxels (6-connected) is solid (a sealed room becomes solid; a room with a doorway stays
  free). The boxes are a greedy merge of the occupied voxels, and their union is exactly the
  voxel set (``maps.voxels``, rasterised back and compared).
- Refused: a mesh with a NaN or infinite vertex, a face index out of range (an OBJ index 0), a
  truncated binary STL, coordinates too large for the pitch (the grid's corners must be
  exact to 1e-6 of a pitch), a grid over ``max_voxels`` or over the memory available, and a
  map file larger than ``maps.format.MAX_MAP_BYTES`` (run_sim would refuse it).

trimesh reads the file (without processing: its vertex merge multiplies by 1e8 into int64 and
overflows for coordinates near 1e11); the voxels, the fill and the checks are ours.
"""
from __future__ import annotations

import math
import re
import struct
import warnings
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

from maps.files import UserFileError, check_user_file
from maps.format import MAX_MAP_BYTES, Map, MapError, format_map
from maps.voxels import greedy_boxes, owners, to_metres

DEFAULT_MAX_VOXELS = 50_000_000   # the voxel grid and its fill must fit in memory
BYTES_PER_VOXEL = 12              # the grid, the fill's labels and masks, at their peak (measured order)
CHECK_POINTS = 12                 # points of each triangle checked against the written boxes


class MeshImportError(MapError):
    """The mesh cannot become a map faithfully: unreadable, empty, not a mesh, malformed, or a
    pitch or size that does not fit."""


@dataclass(frozen=True)
class ImportReport:
    """What the import did: voxel grid shape, voxels the surface touches, voxels after the
    interior fill, the boxes after merging, and the surface points checked inside them."""

    grid_shape: tuple
    surface_voxels: int
    voxels: int
    boxes: int
    checked_points: int = 0


def _precheck(path: Path) -> None:
    """What trimesh would misreport: binary STL sizes, OBJ face indices of 0."""
    suffix = path.suffix.lower()
    size = path.stat().st_size
    if suffix == ".stl":
        with open(path, "rb") as fh:
            head = fh.read(84)
        ascii_stl = head.lstrip()[:5].lower() == b"solid"
        if not ascii_stl:
            if size < 84:
                raise MeshImportError(f"{path}: not a readable mesh: {size} bytes, too short for a binary STL (84-byte header)")
            (count,) = struct.unpack("<I", head[80:84])
            if 84 + 50 * count != size:
                raise MeshImportError(f"{path}: not a readable mesh: a binary STL whose header says {count} triangles "
                                      f"({84 + 50 * count} bytes) but the file has {size} bytes: truncated or corrupt")
    if suffix == ".obj":
        with open(path, "rb") as fh:
            for lineno, raw in enumerate(fh, start=1):
                if raw.startswith(b"f ") or raw.startswith(b"f\t"):
                    for tok in raw.split()[1:]:
                        first = tok.split(b"/")[0]
                        if re.fullmatch(rb"[+-]?0+", first):
                            raise MeshImportError(f"{path}:{lineno}: face index 0 (OBJ indices start at 1)")


def load_mesh(path: str | Path):
    """The mesh in ``path`` as one ``trimesh.Trimesh`` (a scene's geometry concatenated),
    unprocessed (vertices exactly as in the file)."""
    import trimesh

    path = Path(path)
    try:
        check_user_file(path, "mesh file")
        _precheck(path)
    except UserFileError as exc:
        raise MeshImportError(str(exc)) from None
    except OSError as exc:
        raise MeshImportError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with np.errstate(all="ignore"):
                loaded = trimesh.load(str(path), force="mesh", process=False)
    except FileNotFoundError as exc:
        raise MeshImportError(f"{path}: a file it refers to is missing: {exc.filename or exc}") from None
    except MeshImportError:
        raise
    except Exception as exc:  # trimesh raises many kinds for unreadable input
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if isinstance(exc, ImportError):
            reason = "not a mesh trimesh can read"
        raise MeshImportError(f"{path}: not a readable mesh ({reason[:160]})") from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshImportError(f"{path}: not a triangle mesh (got {type(loaded).__name__})")
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    faces = np.asarray(loaded.faces)
    if len(faces) == 0 or len(vertices) == 0:
        raise MeshImportError(f"{path}: the mesh is empty (no faces)")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise MeshImportError(f"{path}: a face refers to vertex {int(faces.max() if faces.max() >= len(vertices) else faces.min())}"
                              f" of {len(vertices)}")
    bad = np.flatnonzero(~np.all(np.isfinite(vertices), axis=1))
    if len(bad):
        raise MeshImportError(f"{path}: vertex {int(bad[0])} is not finite ({vertices[bad[0]].tolist()}): "
                              f"{len(bad)} such vertices")
    return loaded


@numba.njit(cache=True, nogil=True)
def _axis_separates(ax, ay, az, v0, v1, v2, h):
    """True when axis (ax, ay, az) separates the triangle (centred on the cell) from the cell of
    half-size h (the separating-axis test of a triangle and a box)."""
    p0 = ax * v0[0] + ay * v0[1] + az * v0[2]
    p1 = ax * v1[0] + ay * v1[1] + az * v1[2]
    p2 = ax * v2[0] + ay * v2[1] + az * v2[2]
    r = h[0] * abs(ax) + h[1] * abs(ay) + h[2] * abs(az)
    return min(p0, p1, p2) > r or max(p0, p1, p2) < -r


@numba.njit(cache=True, nogil=True)
def _touches(tri, centre, h):
    v0 = tri[0] - centre
    v1 = tri[1] - centre
    v2 = tri[2] - centre
    for k in range(3):   # the cell's face normals
        lo = min(v0[k], v1[k], v2[k])
        hi = max(v0[k], v1[k], v2[k])
        if lo > h[k] or hi < -h[k]:
            return False
    e = (v1 - v0, v2 - v1, v0 - v2)
    n = np.cross(e[0], e[2])
    if _axis_separates(n[0], n[1], n[2], v0, v1, v2, h):
        return False
    for i in range(3):
        for k in range(3):   # edge x unit axis k
            a = np.zeros(3)
            a[k] = 1.0
            c = np.cross(e[i], a)
            if _axis_separates(c[0], c[1], c[2], v0, v1, v2, h):
                return False
    return True


@numba.njit(cache=True, nogil=True)
def _surface_voxels(tris, origin, pitch, shape, guard):
    """Occupied cells: every cell [origin + i pitch, origin + (i+1) pitch] (grown by ``guard``)
    that a triangle touches."""
    occ = np.zeros((shape[0], shape[1], shape[2]), dtype=np.bool_)
    h = np.full(3, 0.5 * pitch + guard)
    centre = np.empty(3)
    for t in range(tris.shape[0]):
        tri = tris[t]
        lo = np.empty(3, dtype=np.int64)
        hi = np.empty(3, dtype=np.int64)
        for k in range(3):
            a = min(tri[0, k], tri[1, k], tri[2, k])
            b = max(tri[0, k], tri[1, k], tri[2, k])
            lo[k] = max(int(math.floor((a - guard - origin[k]) / pitch)) - 1, 0)
            hi[k] = min(int(math.floor((b + guard - origin[k]) / pitch)) + 1, shape[k] - 1)
        for i in range(lo[0], hi[0] + 1):
            for j in range(lo[1], hi[1] + 1):
                for k in range(lo[2], hi[2] + 1):
                    if occ[i, j, k]:
                        continue
                    centre[0] = origin[0] + (i + 0.5) * pitch
                    centre[1] = origin[1] + (j + 0.5) * pitch
                    centre[2] = origin[2] + (k + 0.5) * pitch
                    if _touches(tri, centre, h):
                        occ[i, j, k] = True
    return occ


def _fill(surface: np.ndarray) -> np.ndarray:
    """The surface voxels plus every voxel not reachable from the grid's border through free
    voxels (6-connected)."""
    from scipy import ndimage

    free = ~surface
    labels, _n = ndimage.label(np.pad(free, 1, constant_values=True))
    outside = labels == labels[0, 0, 0]
    return ~outside[1:-1, 1:-1, 1:-1]


def _check_points(tris: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """CHECK_POINTS points of each triangle: its vertices, edge midpoints, centroid and random
    interior points."""
    fixed = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [0.5, 0.5, 0], [0, 0.5, 0.5], [0.5, 0, 0.5],
                      [1 / 3, 1 / 3, 1 / 3]])
    r = rng.random((CHECK_POINTS - len(fixed), 2))
    flip = r.sum(axis=1) > 1
    r[flip] = 1 - r[flip]
    bary = np.vstack([fixed, np.column_stack([r, 1 - r.sum(axis=1)])])
    return np.einsum("pk,tkd->tpd", bary, tris).reshape(-1, 3)


def _uncovered(points: np.ndarray, blocks: np.ndarray, origin: np.ndarray, pitch: float,
               box_of_voxel: np.ndarray) -> np.ndarray:
    """Indices of ``points`` inside no written (closed) box: each point is tested against the
    boxes of the voxels around it (the box the voxel belongs to, as written in metres)."""
    miss = np.ones(len(points), dtype=bool)
    base = np.floor((points - origin) / pitch).astype(np.int64)
    shape = np.array(box_of_voxel.shape)
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                idx = base + [dx, dy, dz]
                ok = np.all((idx >= 0) & (idx < shape), axis=1) & miss
                if not ok.any():
                    continue
                sel = np.flatnonzero(ok)
                ii = idx[sel]
                owner = box_of_voxel[ii[:, 0], ii[:, 1], ii[:, 2]]
                has = owner >= 0
                b = blocks[owner[has]]
                p = points[sel[has]]
                inside = np.all((p >= b[:, :3]) & (p <= b[:, 3:]), axis=1)
                miss[sel[has][inside]] = False
    return np.flatnonzero(miss)


def _available_memory() -> float:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    return float("inf")


def import_mesh(path: str | Path, pitch: float, margin: float = 1.0,
                max_voxels: float = DEFAULT_MAX_VOXELS) -> tuple[Map, ImportReport]:
    """The map of the mesh at ``path``: voxels of ``pitch`` metres covering its surface and its
    closed interiors, merged into boxes, inside a boundary ``margin`` metres around it.
    Raises MeshImportError (one line) on bad input or whatever it cannot represent faithfully."""
    if isinstance(pitch, bool) or not isinstance(pitch, (int, float)) or not math.isfinite(pitch) or pitch <= 0:
        raise MeshImportError(f"--pitch must be a finite number > 0 (m), got {pitch}")
    if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not math.isfinite(margin) or margin < 0:
        raise MeshImportError(f"--margin must be a finite number >= 0 (m), got {margin}")
    if isinstance(max_voxels, bool) or not isinstance(max_voxels, (int, float)) or not max_voxels >= 1:
        raise MeshImportError(f"--max-voxels must be at least 1, got {max_voxels}")
    mesh = load_mesh(path)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    tris = np.ascontiguousarray(vertices[np.asarray(mesh.faces)], dtype=np.float64)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    size = float(np.max(np.abs(np.concatenate([lo, hi]))))
    if size * 2.0 ** -52 * 4 > 1e-6 * pitch:
        raise MeshImportError(f"{path}: coordinates up to {size:.3g} m are too large for a {pitch:g} m pitch "
                              "(the voxel corners could not be placed exactly); use a larger --pitch or move the mesh "
                              "near the origin")
    origin = lo - pitch / 2.0
    shape_f = np.floor((hi - origin) / pitch) + 2
    cells = float(np.prod(shape_f))
    extent = hi - lo
    if not cells <= max_voxels:
        raise MeshImportError(f"{path}: a {pitch:g} m pitch over a {' x '.join(f'{e:.3g}' for e in extent)} m mesh "
                              f"needs about {cells:.3g} voxels (limit {max_voxels:.3g}); use a larger --pitch")
    need = cells * BYTES_PER_VOXEL
    if need > _available_memory() * 0.8:
        raise MeshImportError(f"{path}: {cells:.3g} voxels need about {need / 1e9:.2g} GB, more than this machine has "
                              f"free ({_available_memory() / 1e9:.2g} GB); use a larger --pitch")
    shape = shape_f.astype(np.int64)
    guard = 4 * 2.0 ** -52 * max(size + pitch * float(shape.max()), 1.0)
    surface = _surface_voxels(tris, origin, float(pitch), shape, guard)
    occ = _fill(surface)
    boxes_idx = greedy_boxes(occ)
    box_of_voxel = owners(boxes_idx, occ.shape)
    if not np.array_equal(box_of_voxel >= 0, occ):  # the exact self-check
        raise MeshImportError(f"{path}: greedy merging lost or added voxels (a bug; nothing written)")
    blocks = to_metres(boxes_idx, origin, pitch)
    points = _check_points(tris, np.random.default_rng(0))
    missed = _uncovered(points, blocks, origin, pitch, box_of_voxel)
    if len(missed):
        p = points[missed[0]]
        raise MeshImportError(f"{path}: {len(missed)} points of the mesh's surface are outside the boxes "
                              f"(e.g. ({p[0]:.6g}, {p[1]:.6g}, {p[2]:.6g})); nothing written")
    blo = np.minimum(lo, blocks[:, :3].min(axis=0) if len(blocks) else lo) - margin
    bhi = np.maximum(hi, blocks[:, 3:].max(axis=0) if len(blocks) else hi) + margin
    world = Map(boundary=np.concatenate([blo, bhi]), blocks=blocks, name=Path(path).stem)
    text_size = len(format_map(world).encode())
    if text_size > MAX_MAP_BYTES:
        raise MeshImportError(f"{path}: the map would be {text_size / 2 ** 20:.0f} MiB ({len(blocks)} boxes), over "
                              f"the {MAX_MAP_BYTES // 2 ** 20} MiB a map file may have; use a larger --pitch")
    report = ImportReport(tuple(int(s) for s in occ.shape), int(surface.sum()), int(occ.sum()), len(blocks),
                          len(points))
    return world, report


__all__ = ["DEFAULT_MAX_VOXELS", "ImportReport", "MeshImportError", "import_mesh", "load_mesh"]
