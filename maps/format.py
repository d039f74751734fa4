"""Parsing and validating the ECE276B map format.

One record a line, ``#`` starts a comment, blank lines allowed::

    boundary xmin ymin zmin xmax ymax zmax [r g b]
    block    xmin ymin zmin xmax ymax zmax [r g b]

Coordinates are metres; colours are 0-255 (optional, default grey).
"""
from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np

from maps.files import UserFileError, read_user_file

DEFAULT_COLOR = (120.0, 120.0, 120.0)
MAX_MAP_BYTES = 256 * 1024 * 1024  # refuse absurd files before reading them whole (~2 million boxes at full precision)
_KEYWORDS = ("boundary", "block")


class MapError(ValueError):
    """A map file or map data that cannot be used; the message names file, line and reason."""


@dataclass(frozen=True, eq=False)
class Map:
    """An axis-aligned workspace with closed axis-aligned box obstacles.

    ``boundary``: (6,) ``xmin ymin zmin xmax ymax zmax`` in metres.
    ``blocks``: (N, 6) in the same column order.
    ``colors``: (N, 3) block colours, 0-255.
    ``lines``: (N,) the line of each block in its file (1-based; 0 for a map made in memory).
    """

    boundary: np.ndarray
    blocks: np.ndarray
    colors: np.ndarray = field(default=None)  # type: ignore[assignment]
    name: str = "map"
    source: str = "<memory>"
    lines: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        boundary = _numbers(self.boundary, "boundary", self.source).reshape(-1)
        blocks = _numbers(self.blocks if self.blocks is not None else [], "blocks", self.source)
        if blocks.size % 6 or (blocks.ndim > 1 and blocks.shape[-1] != 6):
            raise MapError(f"{self.source}: blocks need 6 numbers each (xmin ymin zmin xmax ymax zmax), "
                           f"got an array of shape {blocks.shape}")
        blocks = blocks.reshape(-1, 6)
        if boundary.shape != (6,):
            raise MapError(f"{self.source}: boundary needs 6 numbers, got {boundary.size}")
        if not np.all(np.isfinite(boundary)) or not np.all(np.isfinite(blocks)):
            raise MapError(f"{self.source}: coordinates must be finite numbers")
        if np.any(boundary[:3] > boundary[3:]):
            raise MapError(f"{self.source}: boundary has min > max")
        if blocks.size and np.any(blocks[:, :3] > blocks[:, 3:]):
            bad = int(np.argmax(np.any(blocks[:, :3] > blocks[:, 3:], axis=1)))
            raise MapError(f"{self.source}: block {bad} has min > max")
        if self.colors is None:
            colors = np.tile(DEFAULT_COLOR, (len(blocks), 1))
        else:
            colors = _numbers(self.colors, "colors", self.source)
            if colors.size % 3:
                raise MapError(f"{self.source}: colours need 3 numbers each (r g b), got {colors.size} numbers")
            colors = colors.reshape(-1, 3)
            if len(colors) != len(blocks):
                raise MapError(f"{self.source}: {len(colors)} colours for {len(blocks)} blocks")
        lines = np.zeros(len(blocks), dtype=np.int64) if self.lines is None else \
            np.asarray(self.lines, dtype=np.int64).reshape(-1)
        if len(lines) != len(blocks):
            raise MapError(f"{self.source}: {len(lines)} line numbers for {len(blocks)} blocks")
        for name, arr in (("boundary", boundary), ("blocks", blocks), ("colors", colors), ("lines", lines)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def __repr__(self) -> str:
        return f"Map({self.name!r}, boundary={self.boundary.tolist()}, blocks={len(self.blocks)})"


def _numbers(value, what: str, source: str) -> np.ndarray:
    """``value`` as a float array, or a MapError saying what it is instead."""
    if isinstance(value, (str, bytes)):
        raise MapError(f"{source}: {what} must be numbers, not the string {value!r}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise MapError(f"{source}: {what} must be an array of numbers, got {type(value).__name__}") from None
    return arr


def _parse_numbers(tokens: list[str], where: str) -> list[float]:
    values = []
    for tok in tokens:
        try:
            v = float(tok)
        except ValueError:
            raise MapError(f"{where}: {tok!r} is not a number") from None
        if not math.isfinite(v):
            raise MapError(f"{where}: {tok!r} is not a finite number")
        values.append(v)
    return values



# Exact powers of ten: a decimal with a mantissa m <= 2^53 and an exponent |e| <= 22 is
# m * 10^e (or m / 10^-e) rounded once, which is the correctly rounded value (Clinger's fast
# path, as strtod takes it): the same double Python's float() gives.
_POW10 = np.array([10.0 ** k for k in range(23)])
_MAX_EXACT = 2 ** 53
SCAN_PART_BYTES = 8 << 20   # a file this large or larger is scanned in parts, one per core
MAX_SCAN_THREADS = 4


@numba.njit(cache=True, nogil=True, inline="always")
def _separator(c) -> bool:
    """A byte that ends a token: newline, space, tab, carriage return or the '#' of a comment."""
    return c == 10 or c == 32 or c == 9 or c == 13 or c == 35


@numba.njit(cache=True, nogil=True)
def _exponent(data, j):
    """(end, value) of the exponent digits at data[j:] after an 'e' (a sign allowed; the value
    capped at 10^5, far past any double); end -1 when there is no digit."""
    n = data.shape[0]
    neg = j < n and data[j] == 45
    if j < n and (data[j] == 45 or data[j] == 43):
        j += 1
    if j == n or not 48 <= data[j] <= 57:
        return -1, 0
    e = 0
    while j < n and 48 <= data[j] <= 57:
        e = min(e * 10 + (data[j] - 48), 100000)
        j += 1
    return j, -e if neg else e


@numba.njit(cache=True, nogil=True)
def _scan(data, records, pow10, colour):
    """One pass over map bytes (``#`` comments skipped): per record its keyword (1 boundary,
    2 block), line, 6 coordinates and colour (``colour`` when it has none); numbers off the fast
    path as (record, column 0-8, start, end) for ``float``. Returns (ok, records found, ...);
    not ok for any other character, a line of another shape or a token that is not one number.
    ``records``: at least the number of lines."""
    values = np.zeros((records, 6))
    colours = np.empty((records, 3))
    colours[:] = colour
    kind = np.zeros(records, dtype=np.int8)
    line_of = np.zeros(records, dtype=np.int64)
    slow_at = np.empty((16, 4), dtype=np.int64)
    n_slow = 0
    n = data.shape[0]
    r = -1
    t = 0
    line = 1
    i = 0
    while i < n:
        c = data[i]
        if c == 35:   # '#': a comment, to the end of the line
            while i < n and data[i] != 10:
                i += 1
            continue
        if c == 10 or c == 32 or c == 9 or c == 13:
            if c == 10:
                if t != 0 and t != 7 and t != 10:
                    return False, 0, values, colours, kind, line_of, slow_at[:n_slow]
                t = 0
                line += 1
            i += 1
            continue
        if t == 0:
            j = i
            while j < n and not _separator(data[j]):
                j += 1
            r += 1
            if r >= records:
                return False, 0, values, colours, kind, line_of, slow_at[:n_slow]
            line_of[r] = line
            if j - i == 5 and data[i] == 98 and data[i + 1] == 108 and data[i + 2] == 111 \
                    and data[i + 3] == 99 and data[i + 4] == 107:   # block
                kind[r] = 2
            elif j - i == 8 and data[i] == 98 and data[i + 1] == 111 and data[i + 2] == 117 \
                    and data[i + 3] == 110 and data[i + 4] == 100 and data[i + 5] == 97 \
                    and data[i + 6] == 114 and data[i + 7] == 121:   # boundary
                kind[r] = 1
            else:
                return False, 0, values, colours, kind, line_of, slow_at[:n_slow]
        else:
            if t > 9:
                return False, 0, values, colours, kind, line_of, slow_at[:n_slow]
            # the number, inline (a call per number costs as much as its digits): sign,
            # digits with one point, an optional exponent; m holds up to 19 significant digits
            j = i
            neg = data[j] == 45
            if neg or data[j] == 43:
                j += 1
            m = 0
            sig = 0
            exp10 = 0
            seen = False
            point = False
            slow = False
            while j < n:
                d = np.int64(data[j]) - 48
                if 0 <= d <= 9:
                    seen = True
                    if sig < 19:
                        m = m * 10 + d
                        if m:
                            sig += 1
                        if point:
                            exp10 -= 1
                    else:
                        slow = True
                elif d == -2 and not point:   # '.'
                    point = True
                else:
                    break
                j += 1
            if not seen:
                return False, 0, values, colours, kind, line_of, slow_at[:n_slow]
            if j < n and (data[j] == 101 or data[j] == 69):   # e E: rare, so not inlined
                j, e = _exponent(data, j + 1)
                if j < 0:
                    return False, 0, values, colours, kind, line_of, slow_at[:n_slow]
                exp10 += e
            if j < n and not _separator(data[j]):
                return False, 0, values, colours, kind, line_of, slow_at[:n_slow]
            if m == 0 and not slow:
                v = -0.0 if neg else 0.0
            elif slow or m > _MAX_EXACT or exp10 > 22 or exp10 < -22:
                v = 0.0
                if n_slow == slow_at.shape[0]:
                    bigger = np.empty((2 * n_slow, 4), dtype=np.int64)
                    bigger[:n_slow] = slow_at
                    slow_at = bigger
                slow_at[n_slow, 0], slow_at[n_slow, 1], slow_at[n_slow, 2], slow_at[n_slow, 3] = r, t - 1, i, j
                n_slow += 1
            else:
                v = float(m) * pow10[exp10] if exp10 >= 0 else float(m) / pow10[-exp10]
                if neg:
                    v = -v
            if t <= 6:
                values[r, t - 1] = v
            else:
                colours[r, t - 7] = v
        t += 1
        i = j
    if t != 0 and t != 7 and t != 10:
        return False, 0, values, colours, kind, line_of, slow_at[:n_slow]
    return True, r + 1, values, colours, kind, line_of, slow_at[:n_slow]


def _scan_parts(buf: np.ndarray):
    """``_scan`` over ``buf``, cut at newlines into one part per core for a large file (the
    scanner releases the GIL), joined: (coordinates, colours, kind, line_of, slow) or None."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    parts = max(1, min(cores, MAX_SCAN_THREADS, len(buf) // SCAN_PART_BYTES))
    cuts = [0]
    for k in range(1, parts):
        at = len(buf) * k // parts
        nl = np.flatnonzero(buf[at:at + (1 << 16)] == 10)[:1]   # the next newline (a line is short)
        if not len(nl):
            nl = np.flatnonzero(buf[at:] == 10)[:1]
        cuts.append(at + int(nl[0]) + 1 if len(nl) else len(buf))
    cuts.append(len(buf))
    pieces = [buf[a:b] for a, b in zip(cuts[:-1], cuts[1:]) if b > a]
    newlines = [int(np.count_nonzero(piece == 10)) for piece in pieces]
    colour = np.array(DEFAULT_COLOR)
    jobs = [(piece, count + 1, _POW10, colour) for piece, count in zip(pieces, newlines)]
    if len(jobs) == 1:
        results = [_scan(*jobs[0])]
    else:
        with ThreadPoolExecutor(len(jobs)) as pool:
            results = list(pool.map(lambda job: _scan(*job), jobs))
    if not all(ok for ok, *_ in results):
        return None
    out, records, lines, start = [[], [], [], [], []], 0, 0, 0
    for piece, piece_lines, (_ok, count, values, colours, kind, line_of, slow) in zip(pieces, newlines, results):
        slow = slow.copy()
        slow[:, 0] += records
        slow[:, 2:] += start
        for acc, arr in zip(out, (values[:count], colours[:count], kind[:count], line_of[:count] + lines, slow)):
            acc.append(arr)
        records += count
        lines += piece_lines
        start += len(piece)
    if not records:
        return None
    return tuple(a[0] if len(a) == 1 else np.concatenate(a) for a in out)


def _parse_fast(data: bytes):
    """(records (R, 6), colours (R, 3), is_boundary (R,), line numbers (R,)) for a well-formed
    file's bytes, else None.

    Compiled: one pass over the bytes (``_scan``), every number correctly rounded (as
    ``float``; the rare one off the fast path by ``float`` itself). Anything unusual (a byte
    that is not ASCII, another character, a line of another shape, a token that is not exactly
    one number, NaN, infinity, min > max, not exactly one boundary) returns None, and the
    line-by-line parser gives the precise error."""
    if not data or not data.isascii():
        return None
    buf = np.frombuffer(data, dtype=np.uint8)
    parts = _scan_parts(buf)
    if parts is None:
        return None
    records, colours, kind, line_of, slow = parts
    for r, col, i, j in slow.tolist():
        v = float(data[i:j])   # the scanner's grammar is a subset of float's
        if not math.isfinite(v):
            return None
        if col < 6:
            records[r, col] = v
        else:
            colours[r, col - 6] = v
    is_boundary = kind == 1
    if is_boundary.sum() != 1 or np.any(records[:, :3] > records[:, 3:]):
        return None
    return records, colours, is_boundary, line_of


def _fast_map(data: bytes, source: str, name: str | None) -> Map | None:
    fast = _parse_fast(data)
    if fast is None:
        return None
    records, colours, is_boundary, lines = fast
    at = int(np.argmax(is_boundary))
    if at == 0:   # the usual place: views (Map copies them once)
        blocks, colours, lines = records[1:], colours[1:], lines[1:]
    else:
        blocks, colours, lines = (np.delete(a, at, axis=0) for a in (records, colours, lines))
    return Map(boundary=records[at], blocks=blocks, colors=colours, name=name or Path(source).stem, source=source,
               lines=lines)


def _clean(text: str, source: str) -> str:
    if "\x00" in text:
        raise MapError(f"{source}: binary data (NUL byte), not a map file")
    return text.removeprefix("\ufeff")  # a UTF-8 byte-order mark, as some editors write


def parse_map(text: str, source: str = "<string>", name: str | None = None) -> Map:
    """Parse map text; raises MapError naming ``source``, the line number and the reason."""
    text = _clean(text, source)
    fast = _fast_map(text.encode("ascii"), source, name) if text.isascii() else None
    return fast if fast is not None else parse_lines(text, source, name)


def parse_lines(text: str, source: str = "<string>", name: str | None = None) -> Map:
    """``parse_map`` one line at a time: the reference the fast path must agree with, and the
    parser that names the line and the reason of every error."""
    text = _clean(text, source)
    boundary = None
    boundary_line = 0
    blocks: list[list[float]] = []
    colors: list[list[float]] = []
    lines: list[int] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        where = f"{source}:{lineno}"
        keyword, *rest = line.split()
        if keyword not in _KEYWORDS:
            raise MapError(f"{where}: unknown keyword {keyword!r} (expected 'boundary' or 'block')")
        if len(rest) not in (6, 9):
            raise MapError(f"{where}: {keyword} needs 6 coordinates and an optional r g b colour, got {len(rest)} values")
        values = _parse_numbers(rest, where)
        lo, hi = values[0:3], values[3:6]
        for axis, a, b in zip("xyz", lo, hi):
            if a > b:
                raise MapError(f"{where}: {keyword} has {axis}min {a:g} > {axis}max {b:g}")
        color = values[6:9] if len(values) == 9 else list(DEFAULT_COLOR)
        if keyword == "boundary":
            if boundary is not None:
                raise MapError(f"{where}: second boundary (the first is on line {boundary_line})")
            boundary, boundary_line = values[:6], lineno
        else:
            blocks.append(values[:6])
            colors.append(color)
            lines.append(lineno)
    if boundary is None:
        what = "empty file" if not text.strip() else "no boundary line"
        raise MapError(f"{source}: {what}: a map needs exactly one 'boundary' record")
    return Map(
        boundary=np.array(boundary),
        blocks=np.array(blocks, dtype=float).reshape(-1, 6),
        colors=np.array(colors, dtype=float).reshape(-1, 3),
        name=name or Path(source).stem,
        source=source,
        lines=np.array(lines, dtype=np.int64),
    )


def format_map(m: Map) -> str:
    """The map as text in the file format; ``parse_map`` gives back exactly the same numbers."""
    def row(keyword, values, rgb):
        return keyword + " " + " ".join(repr(float(v)) for v in values) + " " + " ".join(f"{c:g}" for c in rgb)
    lines = [row("boundary", m.boundary, DEFAULT_COLOR)]
    lines += [row("block", b, c) for b, c in zip(m.blocks, m.colors)]
    return "\n".join(lines) + "\n"


def read_map_file(path: str | os.PathLike, name: str | None = None) -> Map:
    """Read and parse a map file; every failure is a MapError naming the file."""
    path = Path(path)
    try:
        data = read_user_file(path, MAX_MAP_BYTES, "file")
    except UserFileError as exc:
        raise MapError(str(exc)) from None
    if b"\x00" in data:
        lineno = data[: data.index(b"\x00")].count(b"\n") + 1
        raise MapError(f"{path}:{lineno}: binary data (NUL byte), not a map file")
    data = data.removeprefix(b"\xef\xbb\xbf")  # a UTF-8 byte-order mark, as some editors write
    fast = _fast_map(data, str(path), name)
    if fast is not None:
        return fast
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        lineno = data[: exc.start].count(b"\n") + 1
        raise MapError(f"{path}:{lineno}: undecodable bytes (not UTF-8 text)") from None
    return parse_lines(text, source=str(path), name=name)
