"""Reading a file a user names, with guards: never a hang, never unbounded, one line when refused.

``read_user_file`` opens without blocking (a FIFO cannot hang the run), takes only a regular
file, and reads at most its limit, counted while reading (``/dev/zero`` or a file that grows
cannot exhaust memory). ``parse_json`` is strict JSON: no duplicate keys, no NaN or Infinity,
no number too long or too large for a double, and nesting deep enough to exhaust the stack
refused, not a crash.
Every refusal is a ``UserFileError`` naming the file (and the line where there is one);
callers turn it into their own error type.
"""
from __future__ import annotations

import json
import math
import os
import stat

MAX_JSON_NUMBER_CHARS = 40   # a coordinate, a limit or a seed; 400 digits is a typo or an attack


class UserFileError(ValueError):
    """A file that cannot be read, or is not what it must be (the message is one line)."""


class MissingFileError(UserFileError):
    """The file named does not exist."""


class TooManyNumbersError(UserFileError):
    """A JSON document holding more numbers than its reader allowed (``parse_json``'s ``max_numbers``)."""


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "a special file"


def _open_regular(path: str | os.PathLike, what: str) -> tuple[int, os.stat_result]:
    """(a descriptor, its stat) of a regular file, opened without blocking; UserFileError."""
    shown = os.fspath(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise MissingFileError(f"{shown}: no such file") from None
    except IsADirectoryError:
        raise UserFileError(f"{shown}: is a directory, not a regular file ({what})") from None
    except OSError as exc:
        raise UserFileError(f"{shown}: cannot read: {exc.strerror or exc}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise UserFileError(f"{shown}: is {_kind(st.st_mode)}, not a regular file ({what})")
    return fd, st


def check_user_file(path: str | os.PathLike, what: str = "file") -> None:
    """A regular file that can be opened for reading (nothing is read); raises UserFileError."""
    fd, _st = _open_regular(path, what)
    os.close(fd)


def read_user_file(path: str | os.PathLike, max_bytes: int, what: str = "file") -> bytes:
    """The bytes of a regular file of at most ``max_bytes``; raises UserFileError."""
    shown = os.fspath(path)
    fd, st = _open_regular(path, what)
    try:
        if st.st_size > max_bytes:
            raise UserFileError(f"{shown}: {st.st_size} bytes is too large for a {what} (limit {max_bytes})")
        chunks, total = [], 0
        size = min(st.st_size + 1, max_bytes + 1)   # one read for the stated size (one copy, no join)
        while True:
            chunk = os.read(fd, min(size, max_bytes + 1 - total))   # >= 1: total <= max_bytes here
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            size = 1 << 20
            if total > max_bytes:
                raise UserFileError(f"{shown}: more than {max_bytes} bytes, too large for a {what}")
    except OSError as exc:
        raise UserFileError(f"{shown}: cannot read: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    return b"".join(chunks)   # a single chunk is returned as it is


def read_user_text(path: str | os.PathLike, max_bytes: int, what: str = "file") -> str:
    """``read_user_file`` decoded as UTF-8 (a byte-order mark dropped); raises UserFileError."""
    data = read_user_file(path, max_bytes, what)
    try:
        return data.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise UserFileError(f"{os.fspath(path)}:{line}: undecodable bytes (not UTF-8 text)") from None


def _line_of(text: str, token: str) -> str:
    pos = text.find(token)
    return f":{text.count(chr(10), 0, pos) + 1}" if pos >= 0 else ""


def parse_json(text: str, source: str, nonfinite: bool = False, max_numbers: int | None = None):
    """Strict JSON (see the module docstring); raises UserFileError naming ``source`` and the line.
    ``nonfinite``: NaN, Infinity and numbers beyond a double's range are read (as NaN and
    infinities) for the caller to refuse with its own message, instead of here. ``max_numbers``:
    refuse, as soon as it is passed, a document holding more numbers than this (the memory of
    the parse stays bounded by what the caller could use)."""
    count = [0]
    def pairs(items):
        seen = {}
        for key, value in items:
            if key in seen:
                raise UserFileError(f"{source}{_line_of(text, json.dumps(key))}: the key {key!r} appears twice "
                                    "in one object")
            seen[key] = value
        return seen

    def number(token: str, kind):
        count[0] += 1
        if max_numbers is not None and count[0] > max_numbers:
            raise TooManyNumbersError(f"{source}{_line_of(text, token)}: more than {max_numbers} numbers")
        if len(token) > MAX_JSON_NUMBER_CHARS:
            raise UserFileError(f"{source}{_line_of(text, token)}: a number of {len(token)} characters "
                                f"({token[:12]}...) is not a usable value")
        value = kind(token)
        if isinstance(value, float) and not math.isfinite(value) and not nonfinite:
            raise UserFileError(f"{source}{_line_of(text, token)}: {token} is too large for a double")
        return value

    def constant(name: str):
        raise UserFileError(f"{source}{_line_of(text, name)}: {name} is not a number JSON allows")

    try:
        return json.loads(text, object_pairs_hook=pairs, parse_constant=None if nonfinite else constant,
                          parse_int=lambda t: number(t, int), parse_float=lambda t: number(t, float))
    except json.JSONDecodeError as exc:
        raise UserFileError(f"{source}:{exc.lineno}: not valid JSON ({exc.msg})") from None
    except RecursionError:
        raise UserFileError(f"{source}: nested too deeply") from None
