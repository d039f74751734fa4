import collections
import os
import time

import pytest

os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")

# What each part of the suite covers, for the summary printed at the end (first match wins).
AREAS = [
    ("hardening", "hostile input, the sandbox, limits, outputs"),
    ("tests/maps", "map formats, meshes, path files"),
    ("tests/planners", "A*, Bi-RRT, geometry, registry, conformance"),
    ("tests/bench", "benchmarks and their tables"),
    ("tests/sim/test_flight", "quadrotor flight"),
    ("tests/sim/test_sensing", "quadrotor flight"),
    ("tests/sim/test_aero", "quadrotor flight"),
    ("tests/sim/test_vehicles", "quadrotor flight"),
    ("tests/sim/test_viewer", "the HTML viewer in a browser"),
    ("tests/sim", "run, validate, execution, rendering, plug-ins"),
    ("tests/", "scripts' bad input"),
]
MAX_WORKERS = 8   # the tests start processes of their own and wait on them: one worker more than cores


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels():
    """Compile the numba kernels once, before any test that measures a time limit."""
    from planners.warmup import warm_up

    warm_up()


def pytest_xdist_auto_num_workers(config):
    """``-n auto``: one worker more than there are cores (many tests wait on a process or a
    browser), at most MAX_WORKERS."""
    return max(2, min(MAX_WORKERS, (os.cpu_count() or 1) + 1))


def pytest_collection_modifyitems(config, items):
    """The longest test (marked ``first``) at the very start, then the long end-to-end tests, so
    that no worker starts a long one when the rest are done."""
    items.sort(key=lambda item: (item.get_closest_marker("first") is None, item.get_closest_marker("slow") is None))


def pytest_report_header(config):
    return ("boxplan: the whole suite takes about 5 minutes on 2 cores; -m 'not slow' about a minute "
            "(a summary by area is printed at the end)")


class _Tally:
    def __init__(self):
        self.t0 = time.time()
        self.seconds = collections.Counter()
        self.outcome: dict[str, str] = {}

    def add(self, report) -> None:
        self.seconds[report.nodeid] += report.duration
        if report.when == "call" or report.outcome != "passed":
            if self.outcome.get(report.nodeid) in (None, "passed"):
                self.outcome[report.nodeid] = "xfailed" if hasattr(report, "wasxfail") else report.outcome


_tally = _Tally()


def pytest_runtest_logreport(report):
    _tally.add(report)


def _area(nodeid: str) -> str:
    return next((name for key, name in AREAS if key in nodeid.split("::")[0]), "other")


def pytest_terminal_summary(terminalreporter):
    if not _tally.outcome:
        return
    rows = collections.defaultdict(lambda: collections.Counter())
    for nodeid, outcome in _tally.outcome.items():
        row = rows[_area(nodeid)]
        row[outcome] += 1
        row["seconds"] += _tally.seconds[nodeid]
    tr = terminalreporter
    tr.write_sep("-", "what ran")
    tr.write_line(f"{'area':48s} {'tests':>6s} {'passed':>7s} {'failed':>7s} {'skipped':>8s} {'test-s':>8s}")
    for name in dict.fromkeys(name for _key, name in AREAS + [("", "other")]):   # each area once
        if name in rows:
            r = rows[name]
            total = sum(v for k, v in r.items() if k != "seconds")
            tr.write_line(f"{name:48s} {total:6d} {r['passed']:7d} {r['failed']:7d} {r['skipped']:8d} "
                          f"{r['seconds']:8.0f}")
    tr.write_line(f"(test-s: seconds spent in the area's tests, summed over the workers; "
                  f"wall time {time.time() - _tally.t0:.0f} s)")
