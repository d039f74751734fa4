"""Naming someone else's code (``FILE.py:NAME`` or ``package.module:NAME``) and its memory limit."""
from __future__ import annotations

import numbers
import os
import re
import resource

from maps.files import UserFileError, check_user_file
from planners.problem import InvalidProblem

DEFAULT_MEMORY_LIMIT_BYTES = 4 * 1024 ** 3
MIN_MEMORY_LIMIT_BYTES = 256 * 1024 ** 2   # below this Python and NumPy cannot even start
_MODULE = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")
_NAME = re.compile(r"^[A-Za-z_]\w*$")


class SpecError(InvalidProblem):
    """A spec that names no usable file, module or object, or an unusable limit (bad input: exit 2)."""


def is_spec(name: str) -> bool:
    """Does ``name`` look like ``FILE.py:NAME`` or ``package.module:NAME`` (not a registered name)?"""
    return isinstance(name, str) and ":" in name


def check_spec(spec: str) -> str:
    """The spec, checked as far as can be without running anything of it; raises SpecError."""
    target, sep, name = str(spec).rpartition(":")
    if not sep or not target or not name:
        raise SpecError(f"{spec!r}: expected FILE.py:NAME or package.module:NAME")
    if not _NAME.match(name):
        raise SpecError(f"{spec!r}: {name!r} is not a Python name")
    if target.endswith(".py"):
        try:
            check_user_file(target)
        except UserFileError as exc:
            raise SpecError(str(exc)) from None
    elif not _MODULE.match(target):
        raise SpecError(f"{spec!r}: {target!r} is neither a .py file nor a dotted module name")
    return str(spec)


def absolute_spec(spec: str) -> str:
    """``FILE.py:NAME`` with FILE made absolute (for processes with another working directory,
    e.g. Dask workers); module specs are returned as they are."""
    target, _, name = str(spec).rpartition(":")
    return f"{os.path.abspath(target)}:{name}" if target.endswith(".py") else str(spec)


def address_space_in_force() -> int | None:
    """The address-space limit this process runs under (``ulimit -v``), bytes; None: none."""
    soft, _hard = resource.getrlimit(resource.RLIMIT_AS)
    return None if soft == resource.RLIM_INFINITY else int(soft)


def check_memory_limit(value) -> int:
    """A child's memory limit in bytes: a whole number >= MIN_MEMORY_LIMIT_BYTES; raises SpecError."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < MIN_MEMORY_LIMIT_BYTES:
        raise SpecError(f"--memory-limit must be a whole number of bytes >= {MIN_MEMORY_LIMIT_BYTES} "
                        f"({MIN_MEMORY_LIMIT_BYTES // 1024 ** 2} MiB), got {value}")
    return int(value)


def effective_memory_limit(requested=None) -> tuple[int, str | None]:
    """(the limit a child gets, bytes; a one-line note when it is less than asked for).

    ``requested`` None is the default. A limit above the one this process runs under
    (``ulimit -v``) is lowered to it, since a child cannot be given more; when that is below
    MIN_MEMORY_LIMIT_BYTES no child can run: SpecError."""
    asked = DEFAULT_MEMORY_LIMIT_BYTES if requested is None else check_memory_limit(requested)
    force = address_space_in_force()
    if force is None or force >= asked:
        return asked, None
    if force < MIN_MEMORY_LIMIT_BYTES:
        raise SpecError(f"the address-space limit in force (ulimit -v) is {force / 1024 ** 2:.0f} MiB, below the "
                        f"{MIN_MEMORY_LIMIT_BYTES // 1024 ** 2} MiB a planner's child process needs; raise it")
    what = "the default memory limit" if requested is None else f"--memory-limit {gib(asked)}"
    return force, f"{what} is above the address-space limit in force (ulimit -v, {gib(force)}): the child gets {gib(force)}"


def gib(n: int) -> str:
    """Bytes as GiB (or MiB below one GiB), for messages."""
    return f"{n / 1024 ** 3:.3g} GiB" if n >= 1024 ** 3 else f"{n / 1024 ** 2:.0f} MiB"
