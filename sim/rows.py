"""Long lists kept as arrays: a report's path points and per-segment records (and a timed
polyline's segments, ``sim.motion.trajectory.Segments``).

A 100,000-point path as Python lists and dicts takes some 70 MB; as these views it takes the
arrays' 7 MB. Each behaves as the list it stands for (``len``, indexing, iteration, ``==``
with a list), its items made when asked, and ``sim.outputs`` writes it one item a line without
building the list.
"""
from __future__ import annotations

import json
import math
from collections.abc import Sequence

import numpy as np


class Rows(Sequence):
    """A read-only list whose items are made from arrays on demand (``item(i)``)."""

    def __len__(self) -> int:
        raise NotImplementedError

    def item(self, i: int):
        raise NotImplementedError

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self.item(k) for k in range(*i.indices(len(self)))]
        n = len(self)
        k = i + n if i < 0 else i
        if not 0 <= k < n:
            raise IndexError(f"row {i} of {n}")
        return self.item(k)

    def __iter__(self):
        return (self.item(k) for k in range(len(self)))

    def __eq__(self, other) -> bool:
        if isinstance(other, (Rows, list, tuple)):
            return len(self) == len(other) and all(a == b for a, b in zip(self, other))
        return NotImplemented

    __hash__ = None

    def __repr__(self) -> str:
        return f"{type(self).__name__}({len(self)} rows)"

    def json_items(self):
        """Each item as compact JSON (``", "`` and ``": "`` separators), in order."""
        encode = json.JSONEncoder(allow_nan=False, separators=(", ", ": ")).encode
        return (encode(x) for x in self)


class PointRows(Rows):
    """The rows of a (K, 3) array (m) as [x, y, z] lists of floats."""

    def __init__(self, points):
        self.points = np.array(points, dtype=np.float64).reshape(-1, 3)
        self.points.setflags(write=False)

    def __len__(self) -> int:
        return len(self.points)

    def item(self, i: int) -> list:
        return self.points[i].tolist()

    def json_items(self):
        # repr(float) is what json writes for a float; a non-finite one raises as json would
        if not np.isfinite(self.points).all():
            raise ValueError("Out of range float values are not JSON compliant")
        return (f"[{x!r}, {y!r}, {z!r}]" for x, y, z in self.points.tolist())


class SegmentRecords(Rows):
    """A path's per-segment entries of the validation report (docs/INTERFACE.md, "Validation"):
    ``index``, ``p0``, ``p1``, ``free_exact``, ``free_pybullet``, ``clearance_m`` (None for no
    box at all) for every segment, and the colliding ones' further fields in ``extra`` (by
    position: ``block``, ``map_line``, ``entry_point``, ``entry_t``, ``depth_m``, ``penetration_m``)."""

    def __init__(self, index, p0, p1, free_exact, free_pybullet, clearance_m, extra: dict[int, dict]):
        self.index = np.asarray(index, dtype=np.int64)
        self.p0 = np.asarray(p0, dtype=np.float64).reshape(-1, 3)
        self.p1 = np.asarray(p1, dtype=np.float64).reshape(-1, 3)
        self.free_exact = np.asarray(free_exact, dtype=bool)
        self.free_pybullet = np.asarray(free_pybullet, dtype=bool)
        self.clearance_m = np.asarray(clearance_m, dtype=np.float64)   # inf: no box at all
        self.extra = extra

    def __len__(self) -> int:
        return len(self.index)

    def item(self, i: int) -> dict:
        c = float(self.clearance_m[i])
        seg = {"index": int(self.index[i]), "p0": self.p0[i].tolist(), "p1": self.p1[i].tolist(),
               "free_exact": bool(self.free_exact[i]), "free_pybullet": bool(self.free_pybullet[i]),
               "clearance_m": c if np.isfinite(c) else None}
        seg.update(self.extra.get(i, {}))
        return seg

    def json_items(self):
        # the plain records formatted directly (json writes floats as repr does); the few with
        # further fields through the encoder
        if not (np.isfinite(self.p0).all() and np.isfinite(self.p1).all()):
            raise ValueError("Out of range float values are not JSON compliant")
        encode = json.JSONEncoder(allow_nan=False, separators=(", ", ": ")).encode
        word = {True: "true", False: "false"}
        rows = zip(self.index.tolist(), self.p0.tolist(), self.p1.tolist(), self.free_exact.tolist(),
                   self.free_pybullet.tolist(), self.clearance_m.tolist())
        for i, (index, a, b, fe, fp, c) in enumerate(rows):
            if i in self.extra:
                yield encode(self.item(i))
                continue
            clear = repr(c) if math.isfinite(c) else "null"
            yield (f'{{"index": {index}, "p0": [{a[0]!r}, {a[1]!r}, {a[2]!r}], "p1": [{b[0]!r}, {b[1]!r}, {b[2]!r}], '
                   f'"free_exact": {word[fe]}, "free_pybullet": {word[fp]}, "clearance_m": {clear}}}')

    def finite_clearances(self) -> np.ndarray:
        """The clearances (m) of the segments that have a box to be clear of."""
        return self.clearance_m[np.isfinite(self.clearance_m)]
