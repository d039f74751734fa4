"""Reading a path (a polyline of 3-D points, metres) from a file in any common format.

- ``.npy``: a (K, 3) array (any real dtype);
- ``.json``: a list of triples, or an object with a ``"path"`` list (our report.json is one);
- ``.csv``: comma-separated rows, with or without a header; a header naming ``x``, ``y`` and ``z``
  picks those columns (so our ``trajectory.csv``, ``t,x,y,z``, reads as its positions);
- anything else: whitespace-separated rows (``numpy.savetxt``), ``#`` comments allowed.

Every failure is a ``PathFileError`` naming the file, and the line where there is one.
"""
from __future__ import annotations

import io
import json
import math
import os
import re
import warnings
from pathlib import Path

import numpy as np

from maps.files import TooManyNumbersError, UserFileError, parse_json, read_user_file

MAX_PATH_BYTES = 64 * 1024 * 1024    # 100,000 points take 3-8 MB as text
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
        data = read_user_file(p, MAX_PATH_BYTES, "file")
    except UserFileError as exc:
        raise PathFileError(str(exc)) from None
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


# a report.json holds its path and about eight numbers per segment record (more where one collides)
JSON_NUMBERS_PER_POINT = 20


def _json(p: Path, text: str) -> np.ndarray:
    # refused before parsing: a list of more triples than a path may have (its brackets say so),
    # and, while parsing, a document of more numbers than a path or our report of one could hold
    if text.lstrip()[:1] == "[" and text.count("[") > MAX_PATH_POINTS + 1:
        raise PathFileError(f"{p}: {too_many_points(text.count('[') - 1)}")
    try:
        doc = parse_json(text, str(p), nonfinite=True, max_numbers=JSON_NUMBERS_PER_POINT * MAX_PATH_POINTS)
    except TooManyNumbersError as exc:
        raise PathFileError(f"{exc} (a path has at most {MAX_PATH_POINTS} points)") from None
    except UserFileError as exc:
        raise PathFileError(str(exc)) from None
    if isinstance(doc, dict):
        if "path" not in doc:
            raise PathFileError(f"{p}: a JSON object must have a \"path\" list (keys: {', '.join(map(str, doc))[:200]})")
        doc = doc["path"]
    if not isinstance(doc, list):
        raise PathFileError(f"{p}: a JSON path is a list of [x, y, z] triples, got {type(doc).__name__}")
    if (why := too_many_points(len(doc))) is not None:
        raise PathFileError(f"{p}: {why}")
    for k, item in enumerate(doc):
        if (not isinstance(item, list) or len(item) != 3
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in item)):
            raise PathFileError(f"{p}: point {k} is not a triple of numbers: {json.dumps(item)[:80]}")
        if not all(math.isfinite(v) for v in item):
            raise PathFileError(f"{p}: point {k} is not finite: {item}")
    return np.array(doc, dtype=np.float64).reshape(-1, 3)


_NAME = re.compile(r"^[\"']?[A-Za-z_][^,]*$")   # a column name: starts as a word does, not as a number


def _data_lines(text: str) -> list[tuple[int, str]]:
    """(line number, content) of every line that is not blank or a comment, refusing more than a
    path may have as soon as they are counted (before any number is parsed)."""
    out = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if line:
            out.append((lineno, line))
            if len(out) > MAX_PATH_POINTS + 1:   # a header and the most points a path may have
                raise _TooMany(lineno)
    return out


class _TooMany(Exception):
    def __init__(self, lineno: int):
        self.lineno = lineno


def _number(tok: str) -> float | None:
    try:
        return float(tok)
    except ValueError:
        return None


def _header(p: Path, lineno: int, line: str, tokens: list[str]) -> tuple[list[int], int]:
    """(the x, y, z columns, the row width) a header row names; a row that is not a row of
    names (one bad number among numbers, say) is an error naming its line."""
    if not all(_NAME.match(t) and _number(t) is None for t in tokens):
        bad = next((t for t in tokens if _number(t) is None), tokens[0])
        raise PathFileError(f"{p}:{lineno}: {bad[:40]!r} is not a number (a header names its columns, e.g. x,y,z): "
                            f"{line[:80]!r}")
    names = [t.strip().strip('"').strip("'").lower() for t in tokens]
    if all(n in names for n in "xyz"):
        return [names.index(n) for n in "xyz"], len(names)
    if len(names) == 3:   # a header with other names: the three columns in order
        return [0, 1, 2], 3
    raise PathFileError(f"{p}:{lineno}: a header must name columns x, y and z (got {line[:80]!r})")


def _fast_rows(text: str, sep: str | None) -> np.ndarray | None:
    """``_rows`` for the common file (rows of numbers, an optional header naming the columns,
    ``#`` comments) by numpy's C reader, reading no more rows than a path may have; None for
    anything else, which the line parser then reads or names the line of. numpy parses each
    number as ``float`` does (correctly rounded), so both give the same values."""
    if any(c in text for c in "\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029") or text.count("\r") != text.count("\r\n"):
        return None   # line breaks other than \n and \r\n: numpy would count the lines otherwise
    for lineno, raw in enumerate(text.split("\n", 64)[:64], start=1):   # the header, if any, comes first
        line = raw.split("#", 1)[0].strip()
        if line:
            break
    else:
        return None
    tokens = [t.strip() for t in line.split(sep)] if sep else line.split()
    header = any(_number(t) is None for t in tokens)
    try:
        columns, width = _header(Path("-"), lineno, line, tokens) if header else ([0, 1, 2], 3)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # "input contained no data": the line parser says it better
            rows = np.loadtxt(io.BytesIO(text.encode("utf-8")), dtype=np.float64, delimiter=sep, comments="#",
                              encoding="utf-8",
                              skiprows=lineno if header else 0, max_rows=MAX_PATH_POINTS + 1, ndmin=2)
    except (PathFileError, ValueError):
        return None
    if rows.shape[0] > MAX_PATH_POINTS or rows.shape[1] != width or not np.isfinite(rows).all():
        return None
    return np.ascontiguousarray(rows[:, columns])


def _rows(p: Path, text: str, sep: str | None) -> np.ndarray:
    fast = _fast_rows(text, sep)
    if fast is not None and len(fast):
        return fast
    try:
        lines = _data_lines(text)
    except _TooMany as exc:
        raise PathFileError(f"{p}:{exc.lineno}: {too_many_points(MAX_PATH_POINTS + 1)}") from None
    if not lines:
        raise PathFileError(f"{p}: no points: a path needs at least one")
    rows = []
    columns = width = None   # the x, y, z columns (a header picks them) and the row width
    for lineno, line in lines:
        tokens = [t.strip() for t in line.split(sep)] if sep else line.split()
        values = [_number(t) for t in tokens]
        if any(v is None for v in values):
            if rows or columns is not None:
                bad = tokens[values.index(None)]
                raise PathFileError(f"{p}:{lineno}: not a row of numbers ({bad[:40]!r} is not a number): {line[:80]!r}")
            columns, width = _header(p, lineno, line, tokens)
            continue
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
    if (why := too_many_points(len(rows))) is not None:
        raise PathFileError(f"{p}: {why}")
    return np.array(rows, dtype=np.float64)
