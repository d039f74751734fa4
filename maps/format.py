"""Parsing and validating the ECE276B map format.

One record a line, ``#`` starts a comment, blank lines allowed::

    boundary xmin ymin zmin xmax ymax zmax [r g b]
    block    xmin ymin zmin xmax ymax zmax [r g b]

Coordinates are metres; colours are 0-255 (optional, default grey).
"""
from __future__ import annotations

import math
import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from maps.files import UserFileError, read_user_file

DEFAULT_COLOR = (120.0, 120.0, 120.0)
MAX_MAP_BYTES = 64 * 1024 * 1024  # refuse absurd files before reading them whole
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


_COMMENT = re.compile(r"#[^\n]*")
# characters of a file the fast path reads: keywords, decimal numbers, spaces, tabs, newlines
_NOT_FAST = str.maketrans("", "", "blockundary0123456789.eE+- \t\r\n")


def _parse_fast(text: str):
    """(records (R, 6), colours (R, 3), is_boundary (R,), line numbers (R,)) for a well-formed
    file, else None.

    Vectorised: token counts per line from the bytes, every number from one ``np.fromstring``
    (correctly rounded, as ``float``). Anything unusual (another character, a line of another
    shape, a token that is not exactly one number, NaN, infinity, min > max, not exactly one
    boundary) returns None, and the line-by-line parser gives the precise error."""
    if "#" in text:
        text = _COMMENT.sub("", text)
    if text.translate(_NOT_FAST):
        return None
    data = np.frombuffer(text.encode("ascii"), dtype=np.uint8)
    if not len(data):
        return None
    sep = (data == 32) | (data == 9) | (data == 13) | (data == 10)
    starts = np.flatnonzero(~sep & np.concatenate([[True], sep[:-1]]))
    newlines = np.flatnonzero(data == 10)
    counts = np.bincount(np.searchsorted(newlines, starts), minlength=len(newlines) + 1)
    counts = counts[counts > 0]
    if not len(counts) or not np.all((counts == 7) | (counts == 10)):
        return None
    first = starts[np.concatenate([[0], np.cumsum(counts)[:-1]])]   # each record's first token
    if not np.all(data[first] == ord("b")) or text.count("block") + text.count("boundary") != len(counts):
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            values = np.fromstring(text.replace("boundary", " ").replace("block", " "), sep=" ")
        except (ValueError, DeprecationWarning):
            return None
    per = counts - 1
    if len(values) != per.sum() or not np.all(np.isfinite(values)):
        return None
    offset = np.concatenate([[0], np.cumsum(per)[:-1]])
    records = values[offset[:, None] + np.arange(6)]
    colours = np.where((per == 9)[:, None], values[np.minimum(offset[:, None] + 6 + np.arange(3), len(values) - 1)],
                       np.array(DEFAULT_COLOR))
    is_boundary = data[first + 1] == ord("o")   # "bo(undary)" against "bl(ock)"
    if is_boundary.sum() != 1 or np.any(records[:, :3] > records[:, 3:]):
        return None
    return records, colours, is_boundary, np.searchsorted(newlines, first) + 1


def _clean(text: str, source: str) -> str:
    if "\x00" in text:
        raise MapError(f"{source}: binary data (NUL byte), not a map file")
    return text.removeprefix("\ufeff")  # a UTF-8 byte-order mark, as some editors write


def parse_map(text: str, source: str = "<string>", name: str | None = None) -> Map:
    """Parse map text; raises MapError naming ``source``, the line number and the reason."""
    text = _clean(text, source)
    fast = _parse_fast(text)
    if fast is not None:
        records, colours, is_boundary, lines = fast
        return Map(boundary=records[is_boundary][0], blocks=records[~is_boundary], colors=colours[~is_boundary],
                   name=name or Path(source).stem, source=source, lines=lines[~is_boundary])
    return parse_lines(text, source, name)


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
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        lineno = data[: exc.start].count(b"\n") + 1
        raise MapError(f"{path}:{lineno}: undecodable bytes (not UTF-8 text)") from None
    return parse_map(text, source=str(path), name=name)
