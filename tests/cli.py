"""Running the command-line scripts from the tests."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUN_SIM = ROOT / "scripts" / "run_sim.py"
BENCHMARK = ROOT / "scripts" / "benchmark.py"


def env(**extra) -> dict:
    return dict(os.environ, MESA_SHADER_CACHE_DISABLE="true", **extra)


def run(script: Path, *args, cwd=None, timeout: float = 600, prefix: tuple = (), umask: int | None = None):
    """Run a script to completion; ``prefix`` (e.g. a prlimit command) goes before the interpreter."""
    def preexec():
        if umask is not None:
            os.umask(umask)
    return subprocess.run([*prefix, sys.executable, str(script), *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env(), timeout=timeout, preexec_fn=preexec if umask is not None else None)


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
