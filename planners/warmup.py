"""Compile (or load from numba's on-disk cache) every kernel before anything is timed."""
from __future__ import annotations

import os
import threading

import numpy as np

import maps
from planners import registry
from planners.problem import Problem

_LOCK = threading.Lock()
_WARM: set = set()


def _after_fork_in_child() -> None:
    # a process forked while a warm-up thread held the lock must not wait for a thread it lacks
    global _LOCK
    _LOCK = threading.Lock()


os.register_at_fork(after_in_child=_after_fork_in_child)


def warm_up(name: str | None = None) -> None:
    """Solve two small problems with our planner ``name`` (a variant: its planner's defaults,
    which run the same kernels) once per process, so that later plans time only planning;
    ``name`` None: every one of ours. A peer's or a user's planner plans in its own process:
    nothing of ours to warm here. A warm-up already running (``start_warm_up``) is waited for."""
    with _LOCK:
        if not is_warm(name):
            _warm(name)
            _WARM.add(name)


def is_warm(name: str | None = None) -> bool:
    """Whether ``warm_up(name)`` has run in this process."""
    return name in _WARM or None in _WARM


def start_warm_up(name: str | None = None) -> None:
    """``warm_up(name)`` in a background thread, for a caller with other work first (indexing a
    large map: its kernels release the GIL, so the two share the cores). A failure there is
    left for the caller's own ``warm_up`` to meet and report."""
    def quietly() -> None:
        try:
            warm_up(name)
        except Exception:   # noqa: BLE001  (warm_up in the caller raises it again, in its own thread)
            pass

    threading.Thread(target=quietly, name="warm-up", daemon=True).start()


def _warm(name: str | None) -> None:
    if name is None:
        chosen = registry.bases()
    else:
        e = registry.entry(name)
        if e.peer or e.external:
            return
        chosen = [registry.base_of(name)]
    tiny = maps.Map(boundary=[0, 0, 0, 2, 2, 2], blocks=[[0.9, -1, -1, 1.1, 1.5, 3]], name="warmup")
    # the tiny world leaves some kernels to compile on the first real map (measured: 5 s of the
    # room's first plan_time_s with an empty cache); one default plan on the room covers them
    room = Problem(maps.load_map("room"), *maps.scenario("room"))
    for n in chosen:
        small = {"resolution_m": 0.25} if "resolution_m" in registry.entry(n).options.values() else {}
        registry.make_planner(n, **small).solve(Problem(tiny, [0.2, 0.2, 1.0], [1.8, 0.2, 1.0], clearance=0.01,
                                                        time_limit_s=30), rng=np.random.default_rng(0))
        registry.make_planner(n).solve(room, rng=np.random.default_rng(0))
