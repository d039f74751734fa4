"""What every command-line script shares: a parser whose errors are one line and exit 2, and
argument types that refuse what the scripts cannot use (NaN, infinity, negative counts, unknown
map or planner names, malformed scheduler addresses) before any work starts."""
from __future__ import annotations

import argparse
import atexit
import contextlib
import importlib.util
import json
import logging
import math
import os
import re
import resource
import select
import signal
import socket
import subprocess
import sys
import threading
import time

import maps
from planners.problem import InvalidProblem
from planners.registry import UnknownPlanner, entry, ours, planner_flags
from sim.options import BadInput, options_of
from sim.outputs import Staging


FAST_EXIT = True   # off where a script runs inside another program (the tests' in-process runner)


def leave(code: int) -> None:
    """End the script with ``code`` once its work is written and closed: stdout and stderr
    flushed, logging shut down and the exit handlers run, then ``os._exit``, which skips the
    interpreter's teardown of the compiled kernels (0.3-0.5 s of every run, for nothing).
    With ``FAST_EXIT`` off, or a non-daemon thread still running, a plain ``sys.exit``."""
    others = [t for t in threading.enumerate() if t is not threading.main_thread() and not t.daemon and t.is_alive()]
    if not FAST_EXIT or others:
        sys.exit(code)
    atexit._run_exitfuncs()   # what sys.exit would run (e.g. temporary directories' finalizers)
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


class Parser(argparse.ArgumentParser):
    """``argparse`` with errors as one line on stderr (``PROG: error: ...``) and exit 2."""

    def error(self, message):
        sys.stderr.write(f"{self.prog.removesuffix('.py')}: error: {message}\n")
        raise SystemExit(2)


def bad_input(prog: str, message: str) -> int:
    """Write ``PROG: error: MESSAGE`` (one line) and return exit status 2."""
    sys.stderr.write(f"{prog}: error: {message}\n")
    return 2


def number(text: str) -> float:
    """A finite real number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive(text: str) -> float:
    """A finite number > 0."""
    value = number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not > 0")
    return value


def count(lo: int = 0, hi: int | None = None):
    """An integer from ``lo`` to ``hi``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < lo or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{value} is not in {lo} .. {hi if hi is not None else 'any'}")
        return value
    return parse


def byte_count(text: str) -> int:
    """A byte count: 123, 512M, 4G (binary multiples)."""
    units = {"k": 1024, "m": 1024 ** 2, "g": 1024 ** 3, "t": 1024 ** 4}
    t = text.strip().lower().removesuffix("b").removesuffix("i")
    scale = units.get(t[-1:], 1)
    try:
        value = float(t[:-1] if t[-1:] in units else t) * scale
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a byte count (e.g. 512M, 4G)") from None
    if not math.isfinite(value) or value <= 0 or value > 2 ** 62:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive byte count")
    return int(value)


def names_list(text: str) -> list[str]:
    """A comma list with at least one non-empty name."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise argparse.ArgumentTypeError(f"{text!r} names nothing")
    return items


def bundled_maps(text: str) -> list[str]:
    """A comma list of bundled map names."""
    items = names_list(text)
    for name in items:
        if name not in maps.names():
            raise argparse.ArgumentTypeError(f"unknown map {name!r} (bundled: {', '.join(maps.names())})")
    return items


def our_planners(text: str) -> list[str]:
    """A comma list of our planners (``planners.registry.ours``; hyphens as underscores)."""
    items = [name.replace("-", "_") for name in names_list(text)]
    for name in items:
        if name not in ours():
            raise argparse.ArgumentTypeError(f"{name!r} is not one of our planners ({', '.join(ours())})")
    return items


def planner_names(text: str) -> list[str]:
    """A comma list of planners the registry knows (or FILE.py:NAME specs that exist)."""
    items = names_list(text)
    for name in items:
        try:
            entry(name)
        except UnknownPlanner as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return items


def scheduler_address(text: str) -> str:
    """``tcp://HOST:PORT`` (checked for reachability by ``check_scheduler``)."""
    m = re.fullmatch(r"tcp://([^:/\s]+):(\d{1,5})", text.strip())
    if not m or not 0 < int(m.group(2)) < 65536:
        raise argparse.ArgumentTypeError(f"{text!r}: expected tcp://HOST:PORT")
    return text.strip()


_PROBE = """
import json, sys
from distributed import Client
print("ready", flush=True)
address, timeout_s, wait_s = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
with Client(address, timeout=timeout_s) as client:
    print("connected", flush=True)
    workers = len(client.scheduler_info()["workers"])
    if not workers:
        try:
            client.wait_for_workers(1, timeout=wait_s)
        except Exception:
            pass
        workers = len(client.scheduler_info()["workers"])
    print(json.dumps({"workers": workers}))
"""
PROBE_MEMORY_BYTES = 2 * 1024 ** 3


def check_scheduler(address: str, timeout_s: float = 5.0, wait_workers_s: float = 20.0) -> str | None:
    """None when a Dask scheduler answers at ``address`` within ``timeout_s`` and has a worker
    (waiting up to ``wait_workers_s`` for one), else a one-line reason.

    The first handshake runs in a child process under a time and memory limit: a port that
    accepts and never answers, or answers with garbage (a length prefix of exabytes), is one
    line here instead of a hang or a traceback of ours."""
    if importlib.util.find_spec("distributed") is None:
        return "--scheduler needs dask.distributed: pip install -e '.[cluster]'"
    host, port = address.removeprefix("tcp://").rsplit(":", 1)
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        return f"--scheduler {address}: cannot connect ({exc.strerror or exc})"

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (PROBE_MEMORY_BYTES, PROBE_MEMORY_BYTES))

    proc = subprocess.Popen([sys.executable, "-c", _PROBE, address, str(timeout_s), str(wait_workers_s)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=limit)
    try:   # Python and dask start first (a few seconds); then the handshake has timeout_s, the workers their wait
        first = _line_within(proc, timeout_s + 1.0) if _line_within(proc, 60.0) == "ready" else None
        if first is None and proc.poll() is None:
            return f"--scheduler {address}: the port accepts but gives no Dask answer (waited {timeout_s:g} s)"
        last = _line_within(proc, wait_workers_s + 15.0) if first == "connected" else None
        if last is None and proc.poll() is None:
            return f"--scheduler {address}: the scheduler does not say what workers it has"
    finally:
        proc.kill()
        _out, err = proc.communicate()
    try:
        workers = json.loads(last)["workers"]
    except (ValueError, KeyError, TypeError):
        lines = [line for line in err.splitlines() if line.strip()]
        why = lines[-1].strip()[:160] if lines else f"exit status {proc.returncode}"
        return f"--scheduler {address}: not a Dask scheduler, or it did not answer as one ({why})"
    if workers < 1:
        return f"--scheduler {address}: the scheduler has no workers (waited {wait_workers_s:g} s for one)"
    return None


def _line_within(proc, seconds: float) -> str | None:
    """The next line ``proc`` prints within ``seconds`` (None: none came, or it exited)."""
    ready, _, _ = select.select([proc.stdout], [], [], seconds)
    if not ready:
        return None
    line = proc.stdout.readline()
    return line.strip() or None


def _parser_for(kind: str):
    return {"number": number, "count": int, "text": str, "bytes": byte_count, "point": number}[kind]


def add_options(p, cls, skip=(), helps=None, defaults=None) -> None:
    """Add the flags of the option fields of ``cls`` (``sim.options``) to parser ``p`` (or a
    group): each as declared there, but those named in ``skip``; ``helps``/``defaults``: field
    name -> another help text or default for this script."""
    helps, defaults = helps or {}, defaults or {}
    for name, opt, default in options_of(cls):
        if not opt.cli or name in skip:
            continue
        kw = {"help": helps.get(name, opt.help)}
        default = defaults.get(name, default)
        if opt.kind in ("off", "on"):
            p.add_argument(opt.flag, action="store_true", **kw)
        elif opt.kind == "choice":
            p.add_argument(opt.flag, choices=opt.choices, default=default, **kw)
        elif opt.kind == "point":
            p.add_argument(opt.flag, nargs=3, type=number, metavar=opt.metavar, default=default, **kw)
        else:
            p.add_argument(opt.flag, type=_parser_for(opt.kind), default=default, **kw)


def add_planner_options(p) -> None:
    """Every planner's own flags (``--weight``, ``--resolution``, ``--memory-limit``, ...), as
    their parameter dataclasses declare them (``planners.params.cli``)."""
    for flag, (_field, cli, _default) in planner_flags().items():
        p.add_argument(f"--{flag}", type=_parser_for(cli.kind), default=None, help=cli.help)


def planner_options(args) -> dict:
    """The planners' flags given (flag -> value; None: not given)."""
    return {flag: getattr(args, flag.replace("-", "_")) for flag in planner_flags()}


def add_verbose(p) -> None:
    p.add_argument("-v", "--verbose", action="store_true", help="log what the library does (INFO level) on stderr")


def output_error(exc: OSError) -> str:
    """One line for an output that could not be written."""
    where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
    return (f"cannot write the outputs: {exc.strerror or exc}{where}; nothing of this run was kept and the "
            "earlier outputs are as they were")


def _hard_exit(code: int, message: str, stderr_fd: int) -> None:
    """Leave now, whatever the worker is doing: staged outputs removed, the previous set intact.

    ``stderr_fd`` is a copy of the original stderr: the worker may have pointed fd 2 at
    /dev/null for a moment (PyBullet's start-up chatter is silenced that way)."""
    Staging.discard_all()
    with contextlib.suppress(OSError):
        os.write(stderr_fd, message.encode())
    os._exit(code)


def _interrupt(signum, frame):
    """SIGTERM ends the run like Ctrl-C."""
    raise KeyboardInterrupt


def run_script(prog: str, work, verbose: bool = False) -> tuple[int, str]:
    """Run ``work(progress)`` -> (exit status, text to print) as a script does: progress lines
    with the time on stderr, bad input as one line and exit 2, an output that cannot be
    written as one line and exit 1, Ctrl-C or SIGTERM at any stage as exit 130 within about a
    second with no partial output. The work runs in a thread, so that the main thread stays
    free to obey a signal at once (the compiled kernels release the GIL; a long one would
    otherwise delay Ctrl-C)."""
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    signal.signal(signal.SIGTERM, _interrupt)
    t0 = time.perf_counter()

    def progress(msg: str) -> None:
        sys.stderr.write(f"[{time.perf_counter() - t0:6.1f}s] {msg}\n")
        sys.stderr.flush()

    outcome: dict = {}

    def guarded() -> None:
        try:
            outcome["result"] = work(progress)
        except (BadInput, InvalidProblem) as exc:
            outcome["result"] = bad_input(prog, str(exc)), ""
        except OSError as exc:   # e.g. a full disk while writing: the earlier outputs are as they were
            sys.stderr.write(f"{prog}: error: {output_error(exc)}\n")
            outcome["result"] = 1, ""
        except BaseException as exc:  # handed to the main thread
            outcome["error"] = exc

    worker = threading.Thread(target=guarded, name=prog, daemon=True)
    stderr_fd = os.dup(2)
    try:
        worker.start()
        while worker.is_alive():
            worker.join(0.1)
    except KeyboardInterrupt:
        _hard_exit(130, f"{prog}: interrupted; no partial output was written\n", stderr_fd)
    if "error" in outcome:
        raise outcome["error"]
    return outcome["result"]
