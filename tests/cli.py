"""Running the command-line scripts from the tests."""
from __future__ import annotations

import contextlib
import io
import logging
import os
import runpy
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUN_SIM = ROOT / "scripts" / "run_sim.py"
BENCHMARK = ROOT / "scripts" / "benchmark.py"


def env(**extra) -> dict:
    return dict(os.environ, MESA_SHADER_CACHE_DISABLE="true", **extra)


VALIDATE = ROOT / "scripts" / "validate.py"
# scripts whose runs need no interpreter of their own by default (a user's code, when there is
# any, runs in the sandbox's child either way)
IN_PROCESS = (RUN_SIM, VALIDATE, *(ROOT / "scripts" / f"{name}.py" for name in
                                   ("check_checker", "import_mesh", "make_example_mesh", "plot_blend")))


def run(script: Path, *args, cwd=None, timeout: float = 600, prefix: tuple = (), umask: int | None = None,
        process: bool = False):
    """Run a script to completion; ``prefix`` (e.g. a prlimit command) goes before the interpreter.

    The scripts of ``IN_PROCESS`` run in this process (``run_here``: the same main, outputs and
    exit status, without the second of an interpreter's start-up and its kernels' loading) unless
    the case is about the process itself: ``process=True``, a ``prefix`` or a ``umask`` (and
    ``timeout`` then bounds it). The others start process pools: always a process."""
    if script in IN_PROCESS and not (process or prefix or umask is not None):
        return run_here(script, *args, cwd=cwd)
    return run_process(script, *args, cwd=cwd, timeout=timeout, prefix=prefix, umask=umask)


def run_process(script: Path, *args, cwd=None, timeout: float = 600, prefix: tuple = (), umask: int | None = None):
    """Run a script in an interpreter of its own, to completion."""
    def preexec():
        if umask is not None:
            os.umask(umask)
    return subprocess.run([*prefix, sys.executable, str(script), *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env(), timeout=timeout, preexec_fn=preexec if umask is not None else None)


def run_here(script: Path, *args, cwd=None) -> subprocess.CompletedProcess:
    """Run a script as ``__main__`` in this process, its file descriptors 1 and 2 captured: the
    same code as ``run`` without an interpreter's start-up (for cases that end in a second, such
    as bad input). What the script changes in the process (argv, path, cwd, signal handlers,
    logging) is put back; an exception that escapes it is written to its stderr as a traceback."""
    argv, path, old_cwd = sys.argv[:], sys.path[:], os.getcwd()
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    root = logging.getLogger()
    log_state = (root.handlers[:], root.level)
    streams = sys.stdout, sys.stderr
    saved = [os.dup(1), os.dup(2)]
    import sim.cli

    sim.cli.FAST_EXIT = False   # a script's os._exit would end this process
    code = 0
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        try:
            for s in streams:
                s.flush()
            os.dup2(out.fileno(), 1)
            os.dup2(err.fileno(), 2)
            sys.stdout, sys.stderr = (io.TextIOWrapper(io.FileIO(fd, "w", closefd=False), write_through=True)
                                      for fd in (1, 2))
            root.handlers = []
            sys.argv = [str(script), *map(str, args)]
            if cwd is not None:
                os.chdir(cwd)
            try:
                runpy.run_path(str(script), run_name="__main__")
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
                if isinstance(exc.code, str):
                    sys.stderr.write(exc.code + "\n")
            except BaseException:
                sys.stderr.write(traceback.format_exc())
                code = 1
        finally:
            with contextlib.suppress(Exception):
                sys.stdout.flush()
                sys.stderr.flush()
            sys.stdout, sys.stderr = streams
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            os.chdir(old_cwd)
            sys.argv[:], sys.path[:] = argv, path
            for s, h in handlers.items():
                signal.signal(s, h)
            root.handlers, root.level = log_state
            sim.cli.FAST_EXIT = True
        out.seek(0)
        err.seek(0)
        text = out.read().decode(errors="replace"), err.read().decode(errors="replace")
    return subprocess.CompletedProcess([str(script), *map(str, args)], code, *text)


def run_sim(*args, **kw):
    return run(RUN_SIM, *args, **kw)


def benchmark(*args, **kw):
    return run(BENCHMARK, *args, **kw)


def error_lines(result) -> list[str]:
    return [line for line in result.stderr.splitlines() if line.strip()]


def assert_bad_input(result, needle: str) -> None:
    """Exit 2 with exactly one stderr line containing ``needle`` and no traceback."""
    lines = error_lines(result)
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert needle in lines[0], lines[0]


def interrupt_when(args: list, needle: str, sig=signal.SIGINT, timeout: float = 120.0):
    """Start run_sim, send ``sig`` as soon as a stderr line contains ``needle``.

    Returns (returncode, stderr, seconds from the signal to the exit)."""
    proc = subprocess.Popen([sys.executable, str(RUN_SIM), *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env())
    seen = []
    deadline = time.time() + timeout
    for line in proc.stderr:
        seen.append(line)
        if needle in line or time.time() > deadline:
            break
    t0 = time.perf_counter()
    proc.send_signal(sig)
    _out, rest = proc.communicate(timeout=60)
    return proc.returncode, "".join(seen) + rest, time.perf_counter() - t0
