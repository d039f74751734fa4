"""Someone else's planner or collision checker, run in a child process with time and memory limits.

A spec is ``FILE.py:NAME`` or ``package.module:NAME``. The child (``planners/plugin_child.py``)
imports it as ``python FILE.py`` would set ``sys.path`` (its own directory first), calls it, and
writes the answer to a file; its stdout and stderr go to a log file. Nothing of the user's code
runs in our process: a crash, a hang, a runaway allocation or a flood of output ends the child
and becomes a status (``error``, ``timeout``, ``memory``), never a crash of ours.

Limits: ``RLIMIT_AS`` (address space) for memory; the time limit starts when the user's module
has been imported (imports get ``IMPORT_ALLOWANCE_S`` of their own) and covers the constructor
and the call; at the limit the child's whole process group is killed. Output beyond
``LOG_LIMIT_BYTES`` ends the child (``RLIMIT_FSIZE``).
"""
from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import resource
import select
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from maps.format import DEFAULT_COLOR
from planners.pathfile import too_many_points
from planners.problem import InvalidProblem, Problem, Result, Stats, Status

CHILD = Path(__file__).with_name("plugin_child.py")
DEFAULT_MEMORY_LIMIT_BYTES = 4 * 1024 ** 3
MIN_MEMORY_LIMIT_BYTES = 256 * 1024 ** 2   # below this Python and NumPy cannot even start
IMPORT_ALLOWANCE_S = 30.0                  # for starting Python and importing the user's module
LOG_LIMIT_BYTES = 64 * 1024 ** 2
_MODULE = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")
_NAME = re.compile(r"^[A-Za-z_]\w*$")


class SpecError(InvalidProblem):
    """A spec that names no usable file, module or object (bad input: exit 2)."""


def check_memory_limit(value) -> int:
    """A child's memory limit in bytes: a whole number >= MIN_MEMORY_LIMIT_BYTES; raises SpecError."""
    import numbers

    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < MIN_MEMORY_LIMIT_BYTES:
        raise SpecError(f"--memory-limit must be a whole number of bytes >= {MIN_MEMORY_LIMIT_BYTES} "
                        f"({MIN_MEMORY_LIMIT_BYTES // 1024 ** 2} MiB), got {value}")
    return int(value)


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
        p = Path(target)
        if not p.exists():
            raise SpecError(f"{target}: no such file")
        if not p.is_file():
            raise SpecError(f"{target}: not a regular file")
        try:
            with open(p, "rb"):
                pass
        except OSError as exc:
            raise SpecError(f"{target}: cannot read: {exc.strerror or exc}") from None
    elif not _MODULE.match(target):
        raise SpecError(f"{spec!r}: {target!r} is neither a .py file nor a dotted module name")
    return str(spec)


def absolute_spec(spec: str) -> str:
    """``FILE.py:NAME`` with FILE made absolute (for processes with another working directory,
    e.g. Dask workers); module specs are returned as they are."""
    target, _, name = str(spec).rpartition(":")
    return f"{os.path.abspath(target)}:{name}" if target.endswith(".py") else str(spec)


@dataclass(frozen=True)
class ChildOutcome:
    """What the child did: ``status`` solved | no_path | error | memory | timeout | interface."""

    status: str
    message: str
    data: dict
    wall_s: float
    peak_rss_bytes: int


def _limits(memory_bytes: int):
    def apply():
        resource.setrlimit(resource.RLIMIT_AS, (memory_bytes, memory_bytes))
        resource.setrlimit(resource.RLIMIT_FSIZE, (LOG_LIMIT_BYTES, LOG_LIMIT_BYTES))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    return apply


def run_child(spec: str, request: dict, time_limit_s: float, memory_limit_bytes: int,
              log_path: str | os.PathLike) -> ChildOutcome:
    """Run ``spec`` in a child on ``request`` (arrays and strings: see ``plugin_child``)."""
    with tempfile.TemporaryDirectory(prefix="boxplan-child-") as tmp:
        req = os.path.join(tmp, "request.npz")
        res = os.path.join(tmp, "result.npz")
        np.savez(req, spec=np.asarray(spec), **request)
        r, w = os.pipe()
        env = dict(os.environ, PYTHONUNBUFFERED="1", PYTHONFAULTHANDLER="1")
        t0 = time.perf_counter()
        with open(log_path, "ab") as log:
            try:
                proc = subprocess.Popen([sys.executable, str(CHILD), req, res, str(w)], stdin=subprocess.DEVNULL,
                                        stdout=log, stderr=log, pass_fds=(w,), env=env, start_new_session=True,
                                        preexec_fn=_limits(int(memory_limit_bytes)), close_fds=True)
            finally:
                os.close(w)
            status, message, usage = _watch(proc, r, time_limit_s)
            os.close(r)
        wall = time.perf_counter() - t0
        peak = int(usage.ru_maxrss * 1024) if usage is not None else 0
        data = {}
        if status is None:
            if os.path.exists(res):
                try:
                    with np.load(res, allow_pickle=False) as z:
                        data = {k: z[k] for k in z.files}
                except Exception:  # a child killed while writing its answer
                    data = {}
            status, message = _classify(proc.returncode, data, log_path, memory_limit_bytes, peak)
        return ChildOutcome(status, message, data, wall, peak)


def _reap(proc: subprocess.Popen, block: bool):
    """The child's resource usage once it has exited (None while it runs); sets its returncode."""
    pid, status, usage = os.wait4(proc.pid, 0 if block else os.WNOHANG)
    if pid == 0:
        return None
    proc.returncode = os.waitstatus_to_exitcode(status)
    return usage


def _watch(proc: subprocess.Popen, fd: int, time_limit_s: float):
    """Wait for the child, killing its process group at the limit: (``timeout`` or None, why,
    its resource usage)."""
    deadline = time.perf_counter() + IMPORT_ALLOWANCE_S
    phase = "start"
    open_pipe = True
    while True:
        now = time.perf_counter()
        if now >= deadline:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)
            usage = _reap(proc, block=True)
            if phase == "start":
                return "timeout", f"did not finish importing within {IMPORT_ALLOWANCE_S:g} s: killed", usage
            return "timeout", f"still running at the {time_limit_s:g} s time limit: killed", usage
        wait = min(deadline - now, 0.02)
        if open_pipe:
            ready, _, _ = select.select([fd], [], [], wait)
            if ready:
                chunk = os.read(fd, 16)
                if not chunk:
                    open_pipe = False
                elif b"P" in chunk and phase != "plan":
                    phase = "plan"
                    deadline = time.perf_counter() + time_limit_s
        else:
            time.sleep(wait)
        usage = _reap(proc, block=False)
        if usage is not None:
            # whatever it left running in its group goes too
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)
            return None, "", usage


def _tail(log_path, n: int = 4000) -> str:
    try:
        with open(log_path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            fh.seek(max(0, fh.tell() - n))
            return fh.read().decode("utf-8", "replace")
    except OSError:
        return ""


_MEMORY_WORDS = ("MemoryError", "Cannot allocate memory", "bad_alloc")   # in the log of a child that ran out


def _classify(code: int, data: dict, log_path, memory_limit: int, peak: int) -> tuple[str, str]:
    if "status" in data:
        return str(data["status"]), str(data.get("message", ""))
    tail = _tail(log_path)
    if code < 0:
        name = signal.Signals(-code).name if -code in signal.Signals._value2member_map_ else str(-code)
        if -code == signal.SIGXFSZ:
            return "error", f"wrote more than {LOG_LIMIT_BYTES // 1024 ** 2} MB of output: stopped"
        if any(s in tail for s in _MEMORY_WORDS + ("out of memory",)) or peak > 0.9 * memory_limit:
            return "memory", f"exceeded the {memory_limit / 1024 ** 3:.3g} GiB memory limit (died of {name})"
        return "error", f"died of signal {name}"
    if any(s in tail for s in _MEMORY_WORDS):
        return "memory", f"exceeded the {memory_limit / 1024 ** 3:.3g} GiB memory limit"
    last = [line for line in tail.splitlines() if line.strip()]
    return "error", f"exited with status {code}" + (f": {last[-1].strip()[:200]}" if last else "")


def course_arrays(world_map) -> tuple[np.ndarray, np.ndarray]:
    """The course's ``boundary`` (1, 9) and ``blocks`` (N, 9): xmin ymin zmin xmax ymax zmax r g b."""
    boundary = np.concatenate([np.asarray(world_map.boundary, dtype=np.float64), DEFAULT_COLOR])[None, :]
    blocks = np.hstack([np.asarray(world_map.blocks, dtype=np.float64).reshape(-1, 6),
                        np.asarray(world_map.colors, dtype=np.float64).reshape(-1, 3)])
    return boundary, blocks


@dataclass(frozen=True)
class ExternalParams:
    """A planner written to the course's interface, run in a child process.

    ``spec``: FILE.py:NAME or package.module:NAME; ``memory_limit_bytes``: the child's address
    space; ``seed``: NumPy's (and ``random``'s) global seed in the child; ``log_path``: where its
    output goes (None: a temporary file, removed). The time limit is the problem's. Its path is
    taken as it is (no smoothing) and judged exactly (``planners.exact``)."""

    spec: str
    memory_limit_bytes: int = DEFAULT_MEMORY_LIMIT_BYTES
    seed: int = 0
    log_path: str | None = None
    goal_tolerance_m: float = 1e-6


class ExternalPlanner:
    """``solve(problem)`` runs the user's planner in a child and judges its path exactly.

    Statuses: ``solved`` (the path passed every exact check), ``invalid`` (it did not: the
    result keeps the path and ``stats.extra["judgement"]``), ``no_path`` (it returned None or
    nothing), ``timeout``, ``error``, ``memory``. ``plan_time_s`` is its ``plan()`` call alone."""

    name = "external"

    def __init__(self, params: ExternalParams):
        self.params = params
        self.name = params.spec

    def describe(self) -> dict:
        return {"memory_limit_bytes": self.params.memory_limit_bytes}

    def preflight(self, problem: Problem) -> None:
        """The spec names a file and an object with the course's interface (a child imports it
        and looks, calling nothing); raises SpecError. A module that fails on import is left to
        ``solve``, where it is the planner's ``error``."""
        check_spec(self.params.spec)
        with tempfile.TemporaryDirectory(prefix="boxplan-probe-") as tmp:
            empty = np.zeros((0, 9))
            request = {"mode": np.asarray("probe"), "boundary": np.zeros((1, 9)), "blocks": empty,
                       "start": np.zeros(3), "goal": np.zeros(3), "seed": np.asarray(0)}
            out = run_child(self.params.spec, request, 10.0, self.params.memory_limit_bytes,
                            os.path.join(tmp, "probe.log"))
        if out.status == "interface":
            raise SpecError(out.message)

    def solve(self, problem: Problem, checker=None, rng=None) -> Result:
        from planners.exact import judge_path

        boundary, blocks = course_arrays(problem.map)
        request = {"mode": np.asarray("planner"), "boundary": boundary, "blocks": blocks,
                   "start": np.array(problem.start, dtype=np.float64), "goal": np.array(problem.goal, dtype=np.float64),
                   "seed": np.asarray(int(self.params.seed))}
        own_log = self.params.log_path is None
        log_path = self.params.log_path or tempfile.mkstemp(prefix="boxplan-planner-", suffix=".log")[1]
        try:
            out = run_child(self.params.spec, request, problem.time_limit_s, self.params.memory_limit_bytes, log_path)
        finally:
            if own_log:
                with contextlib.suppress(OSError):
                    os.unlink(log_path)
        if out.status == "interface":
            raise SpecError(out.message)
        extra = {"message": out.message, "child_wall_s": out.wall_s, "peak_rss_bytes": out.peak_rss_bytes,
                 "setup_time_s": float(out.data.get("setup_time_s", 0.0))}
        plan_time = float(out.data.get("plan_time_s", 0.0)) if out.status in ("solved", "no_path") else out.wall_s
        stats = Stats(extra=extra)
        if out.status != "solved":
            return Result(Status(out.status), plan_time_s=plan_time, stats=stats)
        path = np.asarray(out.data["path"], dtype=np.float64)
        if (why := too_many_points(len(path))) is not None:
            extra["message"] = f"plan() returned {why}"
            return Result(Status.ERROR, plan_time_s=plan_time, stats=stats)
        if not np.all(np.isfinite(path)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(path), axis=1))[0])
            extra["message"] = f"plan() returned a path whose point {bad} is not finite: {path[bad].tolist()}"
            return Result(Status.ERROR, plan_time_s=plan_time, stats=stats)
        stats.raw_vertices = stats.final_vertices = len(path)
        judgement = judge_path(problem.map, path, problem.start, problem.goal, problem.clearance,
                               self.params.goal_tolerance_m)
        extra["judgement"] = judgement
        return Result(Status.SOLVED if judgement.valid else Status.INVALID, path, plan_time_s=plan_time,
                      stats=dataclasses.replace(stats, raw_length=judgement.length, final_length=judgement.length))
