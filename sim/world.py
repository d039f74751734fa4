"""A headless PyBullet world built from a map: one static body per box.

``World.segments_free`` is the independent validator: it answers from PyBullet ray tests and
point queries only and shares no code with ``planners.collision``. Each box body is padded by
``PAD_M`` so that rays grazing a face still hit it; a segment passing within about
``PAD_M + PROBE_RADIUS_M`` (< 1e-3 m) of a box may therefore be called blocked, but a segment
that touches a box is never called free.

Bodies are created on demand: before a query, every box whose padded bounds overlap the
bounding box of a queried segment (grown by the validator's reach) is loaded, found by a plain
comparison of bounds (numpy, boxes sorted into columns by xmin and by ymin within a column).
A box outside a segment's bounding box cannot touch the segment, so the answers are those of a
world holding every box, while a million-box map costs only the boxes near the path (PyBullet
needs ~140 us and ~10 KB a body; boxes of one size and colour are created in batches).
Maps of up to ``EAGER_BOXES`` boxes are loaded whole at once, as before.
"""
from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import sys

import numpy as np


@contextlib.contextmanager
def quiet_stdio():
    """Silence what Bullet's C code prints (build time, ``argv[0]=``) on stdout and stderr."""
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = [os.dup(1), os.dup(2)]
    except (OSError, ValueError, AttributeError):
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        try:
            ctypes.CDLL(None).fflush(None)  # C stdio buffers go to /dev/null, not later to the tty
        except (OSError, AttributeError):
            pass
        for fd, copy in ((1, saved[0]), (2, saved[1])):
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


with quiet_stdio():
    import pybullet
    from pybullet_utils import bullet_client

log = logging.getLogger(__name__)

PAD_M = 4e-4            # added to every half-extent of the PyBullet boxes
BATCH_BODIES = 4096     # boxes of one size and colour created by one call
PROBE_RADIUS_M = 2e-4   # radius of the sphere used for point queries
# A segment that passes farther than this from every box is never called blocked (the pad and
# the probe's reach stay below it); planners keep a clearance at least this large by default.
VALIDATOR_MARGIN_M = 1e-3
RAY_CHUNK = 8192        # rayTestBatch silently drops results for batches of 16384
# Bullet's oblique ray-vs-box tests near edges and corners err by about 1e-3 *Bullet units*
# either way (measured). Building the Bullet world in decimetres shrinks that band tenfold,
# so the padded boxes catch every touching segment while over-blocking stays below 1e-3 m.
SCALE = 10.0            # Bullet units per metre
EAGER_BOXES = 5000      # maps up to this size are loaded whole at construction
LOAD_PIECE_M = 1.0      # long segments are cut into pieces this long to find the boxes near them
MAX_PIECES = 4096       # ... but into no more pieces than this


class OwnedClient:
    """A headless (DIRECT) PyBullet client, owned: connected quietly on construction, then
    ``_build()``; disconnected by ``close()``, on leaving a ``with`` block or when collected
    (and at once if ``_build`` fails). Subclasses set their fields before calling this
    ``__init__`` and do their set-up in ``_build``."""

    def __init__(self):
        with quiet_stdio():
            self._client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        self.client_id = self._client._client
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    def _build(self) -> None:
        pass

    @property
    def client(self):
        """The owned ``BulletClient`` (for rendering and tests)."""
        return self._client

    def close(self) -> None:
        client = getattr(self, "_client", None)
        if client is not None:
            try:
                client.disconnect()
            except pybullet.error:
                pass
            self._client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()


class World(OwnedClient):
    """Headless (DIRECT) PyBullet world owning its client; use as a context manager."""

    def __init__(self, world_map, progress=None):
        """``progress(message)``, if given, hears about loads that take more than a few seconds."""
        self.map = world_map
        self._progress = progress
        super().__init__()

    # -- construction -------------------------------------------------------------------
    def _build(self) -> None:
        c = self._client
        c.setGravity(0, 0, 0)
        self.box_ids: list[int] = []
        blocks = np.asarray(self.map.blocks, dtype=float).reshape(-1, 6)
        self._blocks = blocks
        self._loaded = np.zeros(len(blocks), dtype=bool)
        self._index_blocks(blocks)
        probe_shape = c.createCollisionShape(pybullet.GEOM_SPHERE, radius=PROBE_RADIUS_M * SCALE)
        lo = self.map.boundary[:3]
        self._probe = c.createMultiBody(baseMass=0, baseCollisionShapeIndex=probe_shape,
                                        basePosition=((lo - 10.0) * SCALE).tolist())
        # The probe must never collide with anything in a simulation step.
        c.setCollisionFilterGroupMask(self._probe, -1, 0, 0)
        if len(blocks) <= EAGER_BOXES:
            self._create(np.arange(len(blocks)))
        c.performCollisionDetection()

    def _create(self, indices: np.ndarray) -> None:
        """One static body per box index (padded collision shape, true-size visual shape);
        boxes of one size and colour share their shapes and are created in batches."""
        import time

        c = self._client
        t_last, done = time.perf_counter(), 0
        indices = np.asarray(indices, dtype=np.int64)
        if not len(indices):
            return
        keys = np.hstack([self._blocks[indices, 3:] - self._blocks[indices, :3], self.map.colors[indices]])
        _, group = np.unique(keys, axis=0, return_inverse=True)
        by_group = np.argsort(group.reshape(-1), kind="stable")   # each group's boxes in a run, in index order
        starts = np.flatnonzero(np.diff(group.reshape(-1)[by_group], prepend=-1))
        for members in np.split(indices[by_group], starts[1:]):
            box, rgb = self._blocks[members[0]], self.map.colors[members[0]]
            half = ((box[3:] - box[:3]) / 2.0 + PAD_M) * SCALE
            col = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half.tolist())
            vis = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=(half - PAD_M * SCALE).tolist(),
                                      rgbaColor=[*(np.clip(rgb, 0, 255) / 255.0).tolist(), 1.0])
            centres = (self._blocks[members, 3:] + self._blocks[members, :3]) / 2.0 * SCALE
            for s in range(0, len(members), BATCH_BODIES):
                chunk = centres[s:s + BATCH_BODIES]
                if len(chunk) == 1:
                    bodies = [c.createMultiBody(baseMass=0, baseCollisionShapeIndex=col,
                                                baseVisualShapeIndex=vis, basePosition=chunk[0].tolist())]
                else:
                    bodies = list(c.createMultiBody(baseMass=0, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                                                    batchPositions=chunk.tolist()))
                if len(bodies) != len(chunk) or min(bodies) < 0:
                    raise RuntimeError(f"PyBullet refused a box of size {(box[3:] - box[:3]).tolist()}")
                self.box_ids += bodies
                done += len(chunk)
                if self._progress is not None and time.perf_counter() - t_last > 5.0:
                    self._progress(f"PyBullet: created {done} of {len(indices)} box bodies ...")
                    t_last = time.perf_counter()
        self._loaded[indices] = True

    def _index_blocks(self, blocks: np.ndarray) -> None:
        """The boxes sorted by the column (of ``_columns`` equal ones across x) their xmin
        falls in and, within a column, by ymin: ``_near`` reads a few columns' runs."""
        n = len(blocks)
        self._x0 = float(blocks[:, 0].min()) if n else 0.0
        span = float(blocks[:, 0].max()) - self._x0 if n else 0.0
        self._columns = int(np.clip(np.sqrt(n) / 4, 1, 4096))
        self._column_m = span / self._columns if span > 0 else 1.0
        col = self._column_of(blocks[:, 0]).astype(np.int16)   # < 4096 columns: numpy radix-sorts int16
        by_y = np.argsort(blocks[:, 1])
        self._order = by_y[np.argsort(col[by_y], kind="stable")]
        self._ymin_sorted = blocks[self._order, 1]
        self._column_start = np.searchsorted(col[self._order], np.arange(self._columns + 1))
        self._max_width = (blocks[:, 3:5] - blocks[:, 0:2]).max(axis=0) if n else np.zeros(2)

    def _column_of(self, xmin) -> np.ndarray:
        # monotone in xmin (IEEE operations are), so a range of xmin maps to a range of columns
        return np.clip(np.floor((np.asarray(xmin, dtype=float) - self._x0) / self._column_m),
                       0, self._columns - 1).astype(np.int64)

    def _near(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Indices of boxes not loaded yet whose bounds come within the validator's reach of
        the box lo..hi (metres)."""
        reach = 2 * VALIDATOR_MARGIN_M
        lo, hi = lo - reach, hi + reach
        c0, c1 = self._column_of([lo[0] - self._max_width[0], hi[0]])
        runs = []
        for c in range(int(c0), int(c1) + 1):
            a, b = self._column_start[c], self._column_start[c + 1]
            ys = self._ymin_sorted[a:b]
            first = a + np.searchsorted(ys, lo[1] - self._max_width[1], side="left")
            last = a + np.searchsorted(ys, hi[1], side="right")
            if last > first:
                runs.append(self._order[first:last])
        if not runs:
            return np.zeros(0, dtype=np.int64)
        cand = np.concatenate(runs)
        cand = cand[~self._loaded[cand]]
        b = self._blocks[cand]
        keep = np.all(b[:, :3] <= hi, axis=1) & np.all(b[:, 3:] >= lo, axis=1)
        return cand[keep]

    def load_near(self, p0, p1) -> None:
        """Load every box that could touch a segment p0[i]-p1[i] ((M, 3) each, metres).

        Runs of segments whose joint bounding box fits in LOAD_PIECE_M or is not much larger
        than their own are handled in one query; others are split in halves (consecutive
        samples of a motion stay together, scattered segments end up one by one)."""
        if self._loaded.all() or not len(p0):
            return
        p0, p1 = self._pieces(np.asarray(p0, dtype=float).reshape(-1, 3), np.asarray(p1, dtype=float).reshape(-1, 3))
        lo = np.minimum(p0, p1)
        hi = np.maximum(p0, p1)
        todo = [(0, len(lo))]
        need = []
        while todo:
            a, b = todo.pop()
            jlo, jhi = lo[a:b].min(axis=0), hi[a:b].max(axis=0)
            joint = float(np.prod(jhi - jlo + 1e-3))
            own = float(np.prod(hi[a:b] - lo[a:b] + 1e-3, axis=1).sum())
            if b - a == 1 or float((jhi - jlo).max()) <= LOAD_PIECE_M or joint <= 4.0 * own:
                need.append(self._near(jlo, jhi))
            else:
                todo += [(a, (a + b) // 2), ((a + b) // 2, b)]
        new = np.unique(np.concatenate(need)) if need else np.zeros(0, dtype=int)
        if len(new):
            self._create(new)
            self._client.performCollisionDetection()

    @staticmethod
    def _pieces(p0: np.ndarray, p1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Segments cut into pieces of at most LOAD_PIECE_M (at most MAX_PIECES each): the
        pieces' bounding boxes hug a long diagonal segment where its own box would not."""
        length = np.linalg.norm(p1 - p0, axis=1)
        count = np.clip(np.ceil(length / LOAD_PIECE_M), 1, MAX_PIECES).astype(int)
        if count.max() == 1:
            return p0, p1
        seg = np.repeat(np.arange(len(p0)), count)
        k = np.arange(len(seg)) - np.repeat(np.cumsum(count) - count, count)
        t0 = (k / count[seg])[:, None]
        t1 = ((k + 1) / count[seg])[:, None]
        d = p1[seg] - p0[seg]
        return p0[seg] + t0 * d, p0[seg] + t1 * d

    def add_marker(self, position, radius: float = 0.05, rgba=(0.9, 0.1, 0.1, 1.0)) -> int:
        """A visual-only sphere (no collision shape), e.g. the point robot."""
        c = self._client
        vis = c.createVisualShape(pybullet.GEOM_SPHERE, radius=radius * SCALE, rgbaColor=list(rgba))
        return c.createMultiBody(baseMass=0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=vis,
                                 basePosition=(np.asarray(position, float) * SCALE).tolist())

    def move_marker(self, body: int, position) -> None:
        """Move a marker to ``position`` (metres)."""
        self._client.resetBasePositionAndOrientation(
            body, (np.asarray(position, float) * SCALE).tolist(), [0, 0, 0, 1])

    def trace_marker(self, body: int, positions) -> None:
        """Move a marker through ``positions`` (T, 3) metres in turn, ending at the last."""
        reset = self._client.resetBasePositionAndOrientation   # looked up once: 10^5 samples
        still = [0, 0, 0, 1]
        for p in (np.asarray(positions, float).reshape(-1, 3) * SCALE).tolist():
            reset(body, p, still)

    # -- queries ------------------------------------------------------------------------
    def points_free(self, points) -> np.ndarray:
        """(M, 3) -> (M,) bool from PyBullet point queries plus the boundary comparison."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        self.load_near(pts, pts)
        lo, hi = self.map.boundary[:3], self.map.boundary[3:]
        free = np.all((pts >= lo) & (pts <= hi), axis=1)
        c = self._client
        # bound once: the client's attribute lookup costs more than a query of an empty region
        overlapping, reset, closest = c.getOverlappingObjects, c.resetBasePositionAndOrientation, c.getClosestPoints
        reach = (PAD_M + 2 * PROBE_RADIUS_M) * SCALE
        inside = np.flatnonzero(free)
        for first in range(0, len(inside), RAY_CHUNK):   # lists of a chunk at a time: bounded memory
            index = inside[first:first + RAY_CHUNK]
            scaled = pts[index] * SCALE
            for i, near_lo, near_hi, p in zip(index.tolist(), (scaled - reach).tolist(), (scaled + reach).tolist(),
                                              scaled.tolist()):
                near = overlapping(near_lo, near_hi) or ()
                candidates = {body for body, _link in near if body != self._probe}
                if not candidates:
                    continue
                reset(self._probe, p, [0, 0, 0, 1])
                for body in candidates:
                    if closest(self._probe, body, distance=0.0):
                        free[i] = False
                        break
        return free

    def segments_free(self, p0, p1) -> np.ndarray:
        """(M, 3), (M, 3) -> (M,) bool: ray tests both ways plus endpoint queries."""
        a = np.ascontiguousarray(np.asarray(p0, dtype=float).reshape(-1, 3))
        b = np.ascontiguousarray(np.asarray(p1, dtype=float).reshape(-1, 3))
        if a.shape != b.shape:
            raise ValueError(f"p0 and p1 must have the same shape, got {a.shape} and {b.shape}")
        self.load_near(a, b)
        # polylines share their inner points: query each distinct point once
        if len(a) > 1 and np.array_equal(a[1:], b[:-1]):   # a chain: points a[0], b[0], b[1], ...
            point_free = self.points_free(np.vstack([a[:1], b]))
            free = point_free[:-1] & point_free[1:]
        else:
            points, inverse = np.unique(np.vstack([a, b]), axis=0, return_inverse=True)
            point_free = self.points_free(points)[inverse.reshape(-1)]
            free = point_free[: len(a)] & point_free[len(a):]
        moving = np.flatnonzero(free & np.any(a != b, axis=1))
        if len(moving) and self.box_ids:
            hit = self.rays_hit(a[moving], b[moving]) | self.rays_hit(b[moving], a[moving])
            free[moving[hit]] = False
        return free

    def rays_hit(self, origins: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """(M,) bool: does the ray origin->target (metres) hit any box (chunks of <= RAY_CHUNK)."""
        hit = np.zeros(len(origins), dtype=bool)
        c = self._client
        for s in range(0, len(origins), RAY_CHUNK):
            fr = np.ascontiguousarray(origins[s:s + RAY_CHUNK] * SCALE)
            to = np.ascontiguousarray(targets[s:s + RAY_CHUNK] * SCALE)
            results = c.rayTestBatch(fr, to)
            if len(results) != len(fr):
                raise RuntimeError(f"rayTestBatch returned {len(results)} results for {len(fr)} rays")
            hit[s:s + len(fr)] = [r[0] >= 0 and r[0] != self._probe for r in results]
        return hit
