"""Running someone else's code in a child process, under limits that hold for all it starts.

``run_child`` writes the request, starts ``supervisor.py`` (our code, standard library only),
which starts ``child.py`` (which imports the user's module and calls it) and holds it and every
process it starts to the time limit, the memory limit (each process's address space, and all of
them together) and a process count, and ends every one of them when the child is done; see
``supervisor.py`` for how. What the child wrote back is read as untrusted input
(``answer.py``): a malformed answer is that code's ``error``, never ours.
"""
from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from planners.foreign.answer import AnswerError, read_answer, text_field, time_field
from planners.foreign.spec import effective_memory_limit, gib

HERE = Path(__file__).resolve().parent
SUPERVISOR = HERE / "supervisor.py"
CHILD = HERE / "child.py"
IMPORT_ALLOWANCE_S = 30.0        # for starting Python and importing the user's module
LOG_LIMIT_BYTES = 64 * 1024 ** 2
MAX_PROCESSES = 64               # live processes the user's code may have at once
MAX_ANSWER_BYTES = 16 * 1024 ** 2
OUTER_GRACE_S = 30.0             # beyond the limits, before the supervisor itself is ended
STATUSES = ("solved", "no_path", "error", "memory", "interface")
_MEMORY_WORDS = ("MemoryError", "Cannot allocate memory", "bad_alloc", "out of memory")


@dataclass(frozen=True)
class ChildOutcome:
    """What the child did.

    ``status``: solved | no_path | error | memory | timeout | interface; ``message``: one line;
    ``fields`` and ``arrays``: its answer (empty unless it gave a well-formed one);
    ``wall_s``: start to end; ``plan_s`` / ``setup_s``: its timed call, within what was measured
    from outside; ``peak_bytes``: the most memory its processes held together; ``left_running``:
    processes it started that were still running when it was done (all ended); ``partial``: a
    checker's answers so far, when it was stopped before the end."""

    status: str
    message: str
    fields: dict = field(default_factory=dict)
    wall_s: float = 0.0
    arrays: dict = field(default_factory=dict)
    peak_bytes: int = 0
    partial: np.ndarray | None = None
    plan_s: float = 0.0
    namespace: bool = False
    left_running: int = 0
    setup_s: float = 0.0


def run_child(spec: str, request: dict, time_limit_s: float, memory_limit_bytes: int,
              log_path: str | os.PathLike, partial_limit: int = 0) -> ChildOutcome:
    """Run ``spec`` in a child on ``request`` (arrays and strings: see ``child.py``).

    ``partial_limit``: how many streamed answers to read back if the child is stopped early
    (a checker's cases; 0 for a planner)."""
    memory, _note = effective_memory_limit(memory_limit_bytes)
    with tempfile.TemporaryDirectory(prefix="boxplan-child-") as tmp:
        req, answer, partial = (os.path.join(tmp, n) for n in ("request.npz", "answer", "partial"))
        np.savez(req, spec=np.asarray(spec), **request)
        cfg = {"argv": [sys.executable, str(CHILD), req, answer, partial],
               "env": dict(os.environ, PYTHONUNBUFFERED="1", PYTHONFAULTHANDLER="1"),
               "memory_bytes": memory, "group_memory_bytes": memory, "log_limit_bytes": LOG_LIMIT_BYTES,
               "max_processes": MAX_PROCESSES, "import_s": IMPORT_ALLOWANCE_S, "time_s": float(time_limit_s),
               "log_path": os.fspath(log_path), "parent_pid": os.getpid(),
               # a fresh PID namespace where the kernel allows one; the tests also run without
               "namespace": os.environ.get("BOXPLAN_PID_NAMESPACE", "1") != "0"}
        cfg_path = os.path.join(tmp, "supervisor.json")
        with open(cfg_path, "w") as fh:
            json.dump(cfg, fh)
        sup = _supervise(cfg_path, IMPORT_ALLOWANCE_S + float(time_limit_s) + OUTER_GRACE_S)
        return _outcome(sup, answer, partial, partial_limit, log_path, memory, time_limit_s)


def _supervise(cfg_path: str, outer_s: float) -> dict:
    """Start the supervisor and wait for its outcome (ending it after ``outer_s``)."""
    cfg_fd = os.open(cfg_path, os.O_RDONLY)
    out_r, out_w = os.pipe()
    try:
        proc = subprocess.Popen([sys.executable, "-I", str(SUPERVISOR), str(cfg_fd), str(out_w)],
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                pass_fds=(cfg_fd, out_w), close_fds=True)
    finally:
        os.close(cfg_fd)
        os.close(out_w)
    try:
        try:
            proc.wait(timeout=outer_s)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGTERM)   # it ends everything it started, then leaves
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        except BaseException:   # interrupted: the supervisor ends what it started
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGTERM)
            raise
        with os.fdopen(out_r, "rb", closefd=False) as fh:
            raw = fh.read(65536)
    finally:
        os.close(out_r)
    try:
        sup = json.loads(raw.decode())
    except ValueError:
        sup = None
    if not isinstance(sup, dict) or "ended" not in sup:
        return {"ended": "failed", "message": f"the supervisor exited with status {proc.returncode} and no outcome"}
    return sup


def _outcome(sup: dict, answer: str, partial: str, partial_limit: int, log_path, memory: int,
             time_limit_s: float) -> ChildOutcome:
    wall = float(sup.get("wall_s") or 0.0)
    plan_wall = sup.get("plan_wall_s")
    plan_wall = wall if plan_wall is None else float(plan_wall)
    common = {"wall_s": wall, "peak_bytes": int(sup.get("peak_bytes") or 0),
              "left_running": int(sup.get("left_running") or 0), "namespace": bool(sup.get("namespace"))}
    ended = sup["ended"]
    stopped = {"timeout", "memory", "processes", "stopped", "failed"}
    if ended in stopped:
        common["partial"] = _partial(partial, partial_limit) if partial_limit else None
        common["plan_s"] = plan_wall
        if ended == "timeout":
            if sup.get("phase") in ("start", "ready"):
                why = f"did not finish importing within {IMPORT_ALLOWANCE_S:g} s: killed"
            else:
                why = f"still running at the {time_limit_s:g} s time limit: killed"
            return ChildOutcome("timeout", why + _others(sup), **common)
        if ended == "memory":
            return ChildOutcome("memory", f"its processes together held more than the {gib(memory)} memory limit "
                                          f"(at most {sup.get('peak_processes', 1)} at once): killed", **common)
        if ended == "processes":
            return ChildOutcome("error", f"started more than {MAX_PROCESSES} processes at once: killed", **common)
        if ended == "stopped":
            return ChildOutcome("error", "stopped: the run was interrupted", **common)
        return ChildOutcome("error", f"could not be run: {str(sup.get('message', ''))[:200]}", **common)
    try:
        fields, arrays = read_answer(answer, MAX_ANSWER_BYTES)
        status = fields.get("status")
        if not isinstance(status, str) or status not in STATUSES:
            raise AnswerError(f"its answer has the status {str(status)[:40]!r}, not one of {', '.join(STATUSES)}")
    except AnswerError as exc:
        status, message = _classify(sup, log_path, memory)
        if status == "error" and sup.get("exit_code") == 0:
            message = f"{exc}"
        return ChildOutcome(status, message, plan_s=plan_wall, **common)
    message = text_field(fields, "message")
    if common["left_running"] and status in ("solved", "no_path"):
        message = (message + "; " if message else "") + \
            f"{common['left_running']} process{'es' if common['left_running'] > 1 else ''} it started still ran " \
            "when it was done: ended"
    return ChildOutcome(status, message, fields, arrays=arrays, plan_s=time_field(fields, "plan_time_s", plan_wall),
                        setup_s=time_field(fields, "setup_time_s", plan_wall), **common)


def _others(sup: dict) -> str:
    n = int(sup.get("left_running") or 0)
    return f" (and {n} more process{'es' if n > 1 else ''} it started)" if n else ""


def _partial(path: str, limit: int) -> np.ndarray | None:
    """A checker's streamed answers (int8, at most ``limit``), or None."""
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit)
    except OSError:
        return None
    return np.frombuffer(data, dtype=np.int8).copy()


def _tail(log_path, n: int = 4000) -> str:
    try:
        with open(log_path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            fh.seek(max(0, fh.tell() - n))
            return fh.read().decode("utf-8", "replace")
    except OSError:
        return ""


def _classify(sup: dict, log_path, memory: int) -> tuple[str, str]:
    """Status and message of a child that gave no usable answer, from how it ended and its log."""
    tail = _tail(log_path)
    sig, code = sup.get("signal"), sup.get("exit_code")
    if sig is not None:
        name = signal.Signals(sig).name if sig in signal.Signals._value2member_map_ else str(sig)
        if sig == signal.SIGXFSZ:
            return "error", f"wrote more than {LOG_LIMIT_BYTES // 1024 ** 2} MB of output: stopped"
        if any(s in tail for s in _MEMORY_WORDS) or int(sup.get("peak_bytes") or 0) > 0.9 * memory:
            return "memory", f"exceeded the {gib(memory)} memory limit (died of {name})"
        return "error", f"died of signal {name}"
    if any(s in tail for s in _MEMORY_WORDS[:3]):
        return "memory", f"exceeded the {gib(memory)} memory limit"
    last = [line for line in tail.splitlines() if line.strip()]
    return "error", f"exited with status {code}" + (f": {last[-1].strip()[:200]}" if last else "")


def wait_time(limit_s: float) -> float:
    """The longest a child with time limit ``limit_s`` can take, start to end, seconds."""
    return IMPORT_ALLOWANCE_S + limit_s + OUTER_GRACE_S


__all__ = ["ChildOutcome", "run_child", "IMPORT_ALLOWANCE_S", "LOG_LIMIT_BYTES", "MAX_PROCESSES", "wait_time"]
