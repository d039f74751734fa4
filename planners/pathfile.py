"""Reading a path (a polyline of 3-D points, metres) from a file in any common format.

- ``.npy``: a (K, 3) array (any real dtype);
- ``.json``: a list of triples, or an object with a ``"path"`` list (our report.json is one);
- ``.csv``: comma-separated rows, with or without a header; a header naming ``x``, ``y`` and ``z``
  picks those columns (so our ``trajectory.csv``, ``t,x,y,z``, reads as its positions);
- anything else: whitespace-separated rows (``numpy.savetxt``), ``#`` comments allowed.

Every failure is a ``PathFileError`` naming the file, and the line where there is one.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

MAX_PATH_BYTES = 256 * 1024 * 1024
MAX_PATH_POINTS = 100_000     # validating, executing and reporting cost about 0.1 ms and 6 KB a point


def too_many_points(count: int) -> str | None:
    """Why a path of ``count`` points is refused, or None."""
    if count <= MAX_PATH_POINTS:
        return None
    return (f"{count} points is more than the {MAX_PATH_POINTS} a path may have (its vertices need not be its "
            "samples: a straight stretch needs only its two ends)")


class PathFileError(ValueError):
    """A path file that cannot be read as (K, 3) finite numbers; the message names file and line."""


def load_path(path: str | os.PathLike) -> np.ndarray:
    """The (K, 3) float64 points of a path file (K >= 1); raises PathFileError."""
    p = Path(path)
    try:
        if not p.exists():
            raise PathFileError(f"{p}: no such file")
        if not p.is_file():
            raise PathFileError(f"{p}: not a regular file")
        size = p.stat().st_size
        if size > MAX_PATH_BYTES:
            raise PathFileError(f"{p}: {size} bytes is too large for a path file (limit {MAX_PATH_BYTES})")
        data = p.read_bytes()
    except PathFileError:
        raise
    except OSError as exc:
        raise PathFileError(f"{p}: cannot read: {exc.strerror or exc}") from None
    if not data.strip():
        raise PathFileError(f"{p}: empty file: a path needs at least one point")
    suffix = p.suffix.lower()
    if suffix == ".npy" or data.startswith(b"\x93NUMPY"):
        points = _npy(p, data)
    else:
        try:
            text = data.decode("utf-8").removeprefix("\ufeff")
        except UnicodeDecodeError as exc:
            line = data[: exc.start].count(b"\n") + 1
            raise PathFileError(f"{p}:{line}: undecodable bytes (not UTF-8 text, and not a .npy file)") from None
        if suffix == ".json" or text.lstrip()[:1] in ("[", "{"):
            points = _json(p, text)
        else:
            points = _rows(p, text, "," if suffix == ".csv" or ("," in text and suffix != ".txt") else None)
    if points.shape[0] < 1:
        raise PathFileError(f"{p}: no points: a path needs at least one")
    if (why := too_many_points(points.shape[0])) is not None:
        raise PathFileError(f"{p}: {why}")
    return points


def _npy(p: Path, data: bytes) -> np.ndarray:
    import io

    try:
        arr = np.load(io.BytesIO(data), allow_pickle=False)
    except Exception as exc:  # malformed header, pickled objects, truncated data
        raise PathFileError(f"{p}: not a readable .npy array ({exc})") from None
    if not isinstance(arr, np.ndarray) or arr.dtype.kind not in "iuf":
        raise PathFileError(f"{p}: a .npy path must hold real numbers, got dtype {getattr(arr, 'dtype', '?')}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise PathFileError(f"{p}: a path is a (K, 3) array, got shape {arr.shape}")
    arr = arr.astype(np.float64)
    bad = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
    if len(bad):
        raise PathFileError(f"{p}: point {bad[0]} is not finite: {arr[bad[0]].tolist()}")
    return arr


def _json(p: Path, text: str) -> np.ndarray:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PathFileError(f"{p}:{exc.lineno}: not valid JSON ({exc.msg})") from None
    if isinstance(doc, dict):
        if "path" not in doc:
            raise PathFileError(f"{p}: a JSON object must have a \"path\" list (keys: {', '.join(map(str, doc))[:200]})")
        doc = doc["path"]
    if not isinstance(doc, list):
        raise PathFileError(f"{p}: a JSON path is a list of [x, y, z] triples, got {type(doc).__name__}")
    rows = []
    for k, item in enumerate(doc):
        if (not isinstance(item, list) or len(item) != 3
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in item)):
            raise PathFileError(f"{p}: point {k} is not a triple of numbers: {json.dumps(item)[:80]}")
        if not all(math.isfinite(v) for v in item):
            raise PathFileError(f"{p}: point {k} is not finite: {item}")
        rows.append([float(v) for v in item])
    return np.array(rows, dtype=np.float64).reshape(-1, 3)


def _rows(p: Path, text: str, sep: str | None) -> np.ndarray:
    rows = []
    columns = None   # the x, y, z columns a header picks
    width = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        tokens = [t.strip() for t in line.split(sep)] if sep else line.split()
        values = []
        for tok in tokens:
            try:
                values.append(float(tok))
            except ValueError:
                values = None
                break
        if values is None:
            if rows or columns is not None:
                raise PathFileError(f"{p}:{lineno}: not a row of numbers: {line[:80]!r}")
            names = [t.strip().strip('"').lower() for t in tokens]
            if all(n in names for n in "xyz"):
                columns = [names.index(n) for n in "xyz"]
                width = len(names)
                continue
            if len(names) == 3:   # a header with other names: the three columns in order
                columns, width = [0, 1, 2], 3
                continue
            raise PathFileError(f"{p}:{lineno}: a header must name columns x, y and z (got {line[:80]!r})")
        if width is None:
            width = len(values)
            if columns is None:
                if width != 3:
                    raise PathFileError(f"{p}:{lineno}: {width} columns; a path row is x y z (3 numbers)")
                columns = [0, 1, 2]
        if len(values) != width:
            raise PathFileError(f"{p}:{lineno}: {len(values)} columns, expected {width}")
        point = [values[c] for c in columns]
        if not all(math.isfinite(v) for v in point):
            raise PathFileError(f"{p}:{lineno}: not a finite number: {line[:80]!r}")
        rows.append(point)
    if not rows:
        raise PathFileError(f"{p}: no points: a path needs at least one")
    return np.array(rows, dtype=np.float64)
