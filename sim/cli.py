"""What every command-line script shares: a parser whose errors are one line and exit 2, and
argument types that refuse what the scripts cannot use (NaN, infinity, negative counts, unknown
map or planner names, malformed scheduler addresses) before any work starts."""
from __future__ import annotations

import argparse
import math
import re
import sys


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
    import maps

    items = names_list(text)
    for name in items:
        if name not in maps.names():
            raise argparse.ArgumentTypeError(f"unknown map {name!r} (bundled: {', '.join(maps.names())})")
    return items


def our_planners(text: str) -> list[str]:
    """A comma list of our planners (``planners.registry.ours``; hyphens as underscores)."""
    from planners.registry import ours

    items = [name.replace("-", "_") for name in names_list(text)]
    for name in items:
        if name not in ours():
            raise argparse.ArgumentTypeError(f"{name!r} is not one of our planners ({', '.join(ours())})")
    return items


def planner_names(text: str) -> list[str]:
    """A comma list of planners the registry knows (or FILE.py:NAME specs that exist)."""
    from planners.registry import UnknownPlanner, entry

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
    import json
    import resource
    import socket
    import subprocess

    try:
        import distributed  # noqa: F401
    except ImportError:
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
    import select

    ready, _, _ = select.select([proc.stdout], [], [], seconds)
    if not ready:
        return None
    line = proc.stdout.readline()
    return line.strip() or None


def add_flight_options(p) -> None:
    """``--robot``, ``--vehicle``, ``--wind``, ``--gust``, ``--physics-rate``, ``--control-rate``
    (run_sim.py and validate.py --path)."""
    from sim.run import ROBOTS, RunOptions

    p.add_argument("--robot", choices=ROBOTS, default=RunOptions.robot,
                   help="point: the kinematic check; quadrotor: also fly the trajectory with a simulated "
                        "quadrotor in PyBullet's physics (default point)")
    p.add_argument("--vehicle", help="quadrotor parameters, a JSON file of sim.motion.vehicle.Vehicle fields "
                                     "(default: the Crazyflie 2.x)")
    p.add_argument("--wind", nargs=3, type=number, metavar=("VX", "VY", "VZ"), default=RunOptions.wind,
                   help="constant wind, m/s (default 0 0 0)")
    p.add_argument("--gust", type=number, default=RunOptions.gust,
                   help="turbulence RMS per axis, m/s (seeded by --seed; default 0)")
    p.add_argument("--physics-rate", type=number, default=RunOptions.physics_hz,
                   help=f"physics steps per second, >= 500 (default {RunOptions.physics_hz:g})")
    p.add_argument("--control-rate", type=number, default=RunOptions.control_hz,
                   help=f"controller updates per second, >= 100 (default {RunOptions.control_hz:g})")
