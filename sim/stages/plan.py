"""The plan stage: a path, from a planner (``plan``) or from a file (``given``), as a frozen ``Planned``."""
from __future__ import annotations

import contextlib
import dataclasses
import os
import tempfile
import threading
import time
from dataclasses import dataclass

import numpy as np

from planners import registry
from planners.geometry.exact import PathJudgement
from planners.geometry.polyline import path_length
from planners.problem import InvalidProblem, Status
from planners.warmup import is_warm, warm_up
from sim.options import BadInput
from sim.rows import PointRows
from sim.stages.load import Loaded

COMPILE_NOTICE_S = 3.0   # warming up longer than this means numba is compiling: say so
HEARTBEAT_S = 5.0        # a long plan says it is still planning this often


@dataclass(frozen=True)
class Planned:
    """A path and how it came: ``status``, ``path`` (K, 3), ``plan_time_s`` (planning alone),
    ``stats`` (the report's), ``message`` (why a planner gave up, what a plug-in said),
    ``planner`` and ``params`` (as reported), ``judgement`` (a plug-in's path, judged exactly
    already), ``log`` (a plug-in's output, a temporary file the pipeline keeps as planner.log),
    ``seed``; for a given path: ``path_file``."""

    status: Status
    path: np.ndarray
    plan_time_s: float = 0.0
    stats: dict = dataclasses.field(default_factory=dict)
    message: str = ""
    planner: str = ""
    params: dict = dataclasses.field(default_factory=dict)
    judgement: PathJudgement | None = None
    log: str | None = None
    path_file: str | None = None

    @property
    def ok(self) -> bool:
        return self.status is Status.SOLVED

    @property
    def has_path(self) -> bool:
        """A path to verify: solved, or a plug-in's path that its judgement found invalid."""
        return len(self.path) > 0 and self.status in (Status.SOLVED, Status.INVALID)

    def report(self) -> dict:
        out = {"status": self.status.value, "path": PointRows(self.path), "length": path_length(self.path),
               "plan_time_s": self.plan_time_s, "stats": self.stats}
        if self.message:
            out["message"] = self.message
        return out


def warm_kernels(name: str | None = None, progress=None) -> None:
    """Compile or load the planners' kernels before anything is timed, saying so when it is slow
    (loading the cache takes a second; only an empty or stale cache takes longer)."""
    slow = threading.Timer(COMPILE_NOTICE_S, lambda: progress("compiling the planning kernels (the first run after "
                                                              "an install or a change: about a minute) ..."))
    if progress is not None and not is_warm(name):
        slow.start()
    try:
        warm_up(name)
    finally:
        slow.cancel()


def solve(problem, planner, seed: int, progress=None) -> object:
    """``planner.solve`` with a heartbeat: ``progress`` hears "still planning" every HEARTBEAT_S
    seconds of a long plan (the compiled kernels release the GIL, so a timer thread can speak
    while they run)."""
    done = threading.Event()
    t0 = time.perf_counter()

    def tick() -> None:
        while not done.wait(HEARTBEAT_S):
            progress(f"still planning ({time.perf_counter() - t0:.0f} s of {problem.time_limit_s:g} s allowed)")

    if progress is not None:
        threading.Thread(target=tick, daemon=True).start()
    try:
        return planner.solve(problem, rng=np.random.default_rng(seed))
    except InvalidProblem as exc:  # e.g. a grid that would not fit in memory
        raise BadInput(str(exc)) from None
    finally:
        done.set()


def plan(loaded: Loaded, progress=None) -> Planned:
    """Plan ``loaded.problem`` with ``loaded.planner`` (its kernels warmed first, so the plan
    time is planning alone); a plug-in's output goes to a temporary log."""
    opts, planner = loaded.opts, loaded.planner
    seed = opts.seed if opts.seed is not None else 0
    warm_kernels(opts.planner, progress)
    params = dict(planner.describe())
    if registry.entry(opts.planner).seeded:
        params["seed"] = seed
    params["clearance"] = loaded.clearance
    params["time_limit_s"] = loaded.problem.time_limit_s
    log = None
    if loaded.foreign:   # the child's output, kept as OUT/planner.log
        fd, log = tempfile.mkstemp(prefix="boxplan-planner-", suffix=".log")
        os.close(fd)
        planner.params = dataclasses.replace(planner.params, log_path=log)
    if progress is not None:
        progress(f"planning with {planner.name} on {loaded.map.name} ...")
    try:
        result = solve(loaded.problem, planner, seed, progress)
    except BaseException:
        discard_log(log)
        raise
    stats = result.stats.as_dict()
    stats.pop("judgement", None)
    return Planned(result.status, result.path, result.plan_time_s, stats, stats.get("message", ""), planner.name,
                   params, result.stats.extra.get("judgement"), log)


def given(loaded: Loaded) -> Planned:
    """Someone's path (``validate.py --path``), as it is."""
    return Planned(Status.SOLVED, loaded.path, path_file=str(loaded.opts.path))


def discard_log(log: str | None) -> None:
    """Remove a plug-in's temporary log (kept, by then, as OUT/planner.log or not at all)."""
    if log is not None:
        with contextlib.suppress(OSError):
            os.unlink(log)
