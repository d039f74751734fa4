"""Reading what a child wrote: untrusted input, bounded before it is read, checked field by field.

The answer file (written by ``planners/foreign/child.py``, or by whatever the user's code put
in its place) is ``MAGIC``, one line of JSON ``{"fields": {...}, "arrays": [{"name", "dtype",
"shape"}, ...]}`` and then the arrays' bytes in that order, nothing more. ``read_answer`` refuses
anything else with an ``AnswerError`` saying what is wrong; it never reads more than
``max_bytes``, never makes an array larger than the file holds, and never unpickles.
"""
from __future__ import annotations

import json
import math
import os

import numpy as np

MAGIC = b"BOXPLAN-ANSWER 1\n"
MAX_HEADER_BYTES = 64 * 1024
DTYPES = {"<f8": np.float64, "|i1": np.int8}   # the only array types an answer may hold
MAX_MESSAGE_CHARS = 2000


class AnswerError(ValueError):
    """An answer file that is not a well-formed answer (the child's fault: its ``error``)."""


def _strict_pairs(pairs):
    keys = [k for k, _ in pairs]
    if len(set(keys)) != len(keys):
        raise AnswerError("its header repeats a key")
    return dict(pairs)


def _refuse_constant(name):
    raise AnswerError(f"its header holds {name}")


def read_answer(path: str | os.PathLike, max_bytes: int) -> tuple[dict, dict]:
    """(fields, arrays) of an answer file of at most ``max_bytes``; raises AnswerError."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW)
    except FileNotFoundError:
        raise AnswerError("it wrote no answer") from None
    except OSError as exc:
        raise AnswerError(f"its answer cannot be opened ({exc.strerror or exc})") from None
    try:
        st = os.fstat(fd)
        if not (st.st_mode & 0o170000) == 0o100000:
            raise AnswerError("its answer is not a regular file")
        if st.st_size > max_bytes:
            raise AnswerError(f"its answer is {st.st_size} bytes, more than the {max_bytes} an answer may be")
        with os.fdopen(fd, "rb", closefd=False) as fh:
            data = fh.read(max_bytes + 1)
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise AnswerError(f"its answer is more than the {max_bytes} bytes an answer may be")
    return parse_answer(data)


def parse_answer(data: bytes) -> tuple[dict, dict]:
    """(fields, arrays) of an answer's bytes; raises AnswerError."""
    if not data.startswith(MAGIC):
        raise AnswerError("its answer file does not start as an answer does")
    end = data.find(b"\n", len(MAGIC), len(MAGIC) + MAX_HEADER_BYTES)
    if end < 0:
        raise AnswerError("its answer has no header line (or one over 64 KB)")
    try:
        header = json.loads(data[len(MAGIC):end].decode("utf-8"), object_pairs_hook=_strict_pairs,
                            parse_constant=_refuse_constant)
    except AnswerError:
        raise
    except (ValueError, RecursionError) as exc:
        raise AnswerError(f"its answer's header is not JSON ({exc.__class__.__name__})") from None
    if not isinstance(header, dict) or set(header) != {"fields", "arrays"} or not isinstance(header["fields"], dict) \
            or not isinstance(header["arrays"], list):
        raise AnswerError("its answer's header is not {\"fields\": {...}, \"arrays\": [...]}")
    arrays, offset = {}, end + 1
    for item in header["arrays"]:
        if not isinstance(item, dict) or set(item) != {"name", "dtype", "shape"} or not isinstance(item["name"], str):
            raise AnswerError("its answer describes an array badly")
        dtype = DTYPES.get(item["dtype"]) if isinstance(item["dtype"], str) else None
        if dtype is None:
            raise AnswerError(f"its answer holds an array of type {str(item['dtype'])[:20]!r}")
        shape = item["shape"]
        if not isinstance(shape, list) or len(shape) > 4 or \
                not all(isinstance(n, int) and not isinstance(n, bool) and 0 <= n <= len(data) for n in shape):
            raise AnswerError(f"its answer gives the array {item['name'][:40]!r} an impossible shape")
        size = math.prod(shape) * np.dtype(dtype).itemsize
        if item["name"] in arrays or offset + size > len(data):
            raise AnswerError(f"its answer's array {item['name'][:40]!r} is repeated or longer than the file")
        arrays[item["name"]] = np.frombuffer(data, dtype=dtype, count=math.prod(shape), offset=offset) \
            .reshape(shape).copy()
        offset += size
    if offset != len(data):
        raise AnswerError("its answer has bytes after its arrays")
    return header["fields"], arrays


def text_field(fields: dict, key: str, default: str = "") -> str:
    """A field as one line of text (anything else becomes its short description)."""
    value = fields.get(key, default)
    if not isinstance(value, str):
        value = default if value is None else f"<{type(value).__name__}>"
    line = " ".join(value.split())
    return line[:MAX_MESSAGE_CHARS]


def time_field(fields: dict, key: str, upper: float) -> float:
    """A time the child reports, in [0, ``upper``] (what we measured from outside): a missing,
    non-numeric, non-finite or impossible value becomes ``upper``, a negative one 0."""
    value = fields.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return float(upper)
    return float(min(max(value, 0.0), upper))
